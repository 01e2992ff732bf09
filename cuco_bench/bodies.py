"""Body utilities: EvoGym's random sampler, mutation, a canonical hash, and JSON/npy files."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .atomic import atomic_write
from .errors import UserError
from .sim.body import as_body_array, is_valid_body, validate_body
from .store import is_npy_file

# EvoGym's sampling distribution per cell: empty 3/7, rigid, soft, H and V actuator 1/7 each
CELL_PROBS = np.array([3, 1, 1, 1, 1], dtype=np.float64) / 7.0
MAX_TRIES = 100_000
MUTATION_ATTEMPTS = 50  # EvoGym's GA: mutate(..., num_attempts=50)


def sample_body(shape: tuple[int, int], rng: np.random.Generator, probs=CELL_PROBS) -> np.ndarray:
    """A random valid body of ``shape``: cells drawn from ``probs``, redrawn until valid (EvoGym's sampler)."""
    shape = tuple(int(s) for s in shape)
    if len(shape) != 2 or min(shape) < 1:
        raise ValueError(f"body shape must be two positive integers, got {shape}")
    for _ in range(MAX_TRIES):
        body = rng.choice(5, size=shape, p=probs)
        if is_valid_body(body):
            return body.astype(np.int64)
    raise RuntimeError(f"no valid body of shape {shape} in {MAX_TRIES} draws")


def try_mutate(
    body, rng: np.random.Generator, rate: float = 0.1, probs=CELL_PROBS, num_attempts: int = MUTATION_ATTEMPTS
) -> np.ndarray | None:
    """EvoGym's ``mutate`` (``utils/algo_utils.py``): up to ``num_attempts`` attempts, each redrawing every
    cell with probability ``rate`` from ``probs``; the attempts accumulate (each one mutates the previous
    attempt's child again, not the parent) and the first valid child is returned, which may equal the
    parent. ``None`` after ``num_attempts`` invalid children (EvoGym's GA then picks a parent anew)."""
    child = validate_body(body).copy()
    if not 0.0 < rate <= 1.0:
        raise ValueError(f"mutation rate must be in (0, 1], got {rate}")
    for _ in range(int(num_attempts)):
        redraw = rng.random(child.shape) < rate
        child = np.where(redraw, rng.choice(5, size=child.shape, p=probs), child)
        if is_valid_body(child):
            return child.astype(np.int64)
    return None


def mutate_body(
    body,
    rng: np.random.Generator,
    rate: float = 0.1,
    probs=CELL_PROBS,
    exclude=None,
    num_attempts: int = MUTATION_ATTEMPTS,
) -> np.ndarray:
    """A child of ``body`` that is valid, different from the parent and (if given) not in ``exclude`` (a set
    of :func:`body_hash` values): :func:`try_mutate` from the parent again until it gives one."""
    parent = validate_body(body)
    for _ in range(max(MAX_TRIES // max(int(num_attempts), 1), 1)):
        child = try_mutate(parent, rng, rate, probs, num_attempts)
        if child is None or np.array_equal(child, parent):
            continue
        if exclude is not None and body_hash(child) in exclude:
            continue
        return child
    raise RuntimeError(f"no valid new child of this body in {MAX_TRIES} draws")


def body_hash(body) -> str:
    """A canonical hash of a body: its shape and cells exactly (padding changes where a body starts,
    so bodies are not cropped)."""
    arr = as_body_array(body)
    return hashlib.sha1(f"{arr.shape}".encode() + arr.astype(np.int8).tobytes()).hexdigest()[:16]


def save_body(body, path) -> Path:
    """Write a body as JSON (a nested list, row 0 = top), atomically."""
    text = json.dumps(as_body_array(body).tolist()) + "\n"
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def check_task_body(task, body) -> np.ndarray:
    """A body a user gave (a file's, a run's best) checked for ``task`` (a task class) before anything is
    built: valid and within its design space, else a one-line ``UserError`` saying why, as the env would
    (whose own check, a ``ValueError``, is for the bodies an algorithm makes: one that fails is a bug)."""
    try:
        return validate_body(body, max_shape=task.design_space)
    except ValueError as exc:
        raise UserError(f"{task.__name__}: {exc}") from None


def load_body(path) -> np.ndarray:
    """Read a body from a JSON file (a nested list, or an object with a "body" key) or a ``.npy``.

    Every problem (missing, a directory, unreadable, not JSON or numpy, not a valid body) is a
    one-line ``UserError`` naming the file."""
    path = Path(path)
    name = f"body file {str(path)!r}"
    if not path.exists():
        raise UserError(f"{name} does not exist")
    if path.is_dir():
        raise UserError(f"{name} is a directory; give a JSON nested list or a .npy file")
    try:
        if path.suffix == ".npy":
            if not is_npy_file(path):
                raise UserError(f"{name} is not a .npy array file (it does not begin as numpy.save writes one)")
            data = np.load(path, allow_pickle=False)
        else:
            try:
                data = json.loads(path.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                where = f"{exc.msg}, line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else "not text"
                raise UserError(f"{name} is not valid JSON ({where})") from None
            if isinstance(data, dict):
                if "body" not in data:
                    raise UserError(f"{name} holds an object without a 'body' key")
                data = data["body"]
    except OSError as exc:
        raise UserError(f"{name} could not be read: {exc.strerror or exc}") from None
    except ValueError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise UserError(msg if msg.startswith(name) else f"{name} could not be read: {msg}") from None
    try:
        return as_body_array(data)
    except (ValueError, TypeError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise UserError(f"{name} does not hold a valid body: {msg}") from None
