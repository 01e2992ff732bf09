"""The results store (docs/design.md, "The results store, checkpoints and resume"): one directory per (scale, task, algorithm, seed) run.

::

    results/<scale>/<task>/<algo>/seed-<n>/
        config.json            what ran: task, algorithm, seed, scale, budget, the algorithm's config
        progress.csv           one row per algorithm step: env steps, wall time, best and current score, ...
        checkpoints/ckpt-<step>.pt (+ .sha256)   the last checkpoint (none once finished with --drop-checkpoints)
        checkpoints/previous/ckpt-<step>.pt     the one before it, the fallback if the last is damaged (a
                               folder of its own, so that a campaign commits the last checkpoint alone)
        best_body.json         the best body found
        best_controller.pt     its controller
        summary.json           the final score (5 deterministic test episodes) and the run's totals
        .lock                  "<host> <pid>" of the runner working on the run, which holds a flock on it

Every file is written atomically (a temporary file, then a rename), so a killed run never leaves a
half-written file behind; checkpoints also carry a checksum, and a damaged one is skipped. A checkpoint
also carries its run's identity (:func:`run_identity`: a hash of config.json's task, algorithm, seed,
scale, budget and settings, and the checkpoint's step), so a run never resumes from another run's state.

No file a run reads can run code: checkpoints and controllers hold only tensors and plain containers
(dict, list, tuple, str, int, float, bool, None) and are read with ``torch.load(..., weights_only=True)``;
:meth:`RunDir.save_checkpoint` refuses a payload holding anything else, naming where it is.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from pathlib import Path

import numpy as np

from .atomic import atomic_write_bytes, jsonable
from .errors import UserError
from .locks import DirLock

KEEP_CHECKPOINTS = 2
# Every file cuco-bench writes carries a format tag "<kind>/<version>" (a queue file may begin with a
# "# cuco-bench-queue/1" line; one without is version 1). A reader meets a newer version with
# check_format's one line.
CHECKPOINT_FORMAT = "cuco-bench-checkpoint/1"
CONFIG_FORMAT = "cuco-bench-config/1"
SUMMARY_FORMAT = "cuco-bench-summary/1"
QUEUE_FORMAT = "cuco-bench-queue/1"
PLAIN_TYPES = (str, int, float, bool, type(None))


def newer_format(tag, reads: str) -> str | None:
    """Why a file tagged ``tag`` cannot be read by a reader of format ``reads`` (both "<kind>/<version>")
    when the file is that kind at a later version: "written by a newer cuco-bench (format 2); this one
    reads format 1". None otherwise (the same version, an older one, or another kind of file)."""
    kind, _, version = str(tag).rpartition("/")
    own_kind, _, own = reads.rpartition("/")
    if kind == own_kind and version.isdigit() and own.isdigit() and int(version) > int(own):
        return f"written by a newer cuco-bench (format {version}); this one reads format {own}"
    return None


def check_format(tag, reads: str, name: str) -> None:
    """A one-line ``UserError`` "<name> was written by a newer cuco-bench ..." for :func:`newer_format`."""
    why = newer_format(tag, reads)
    if why:
        raise UserError(f"{name} was {why}")


def run_dir(results: Path, scale: str, task_short: str, algo: str, seed: int) -> Path:
    return Path(results) / scale / task_short / algo / f"seed-{seed}"


def check_plain(x, where: str = "payload") -> None:
    """Raise ``TypeError`` naming the first value in ``x`` that is not a tensor, a plain container (dict,
    list, tuple, set) or a plain value (str, int, float, bool, None): what ``weights_only=True`` reads."""
    import torch  # (import cost: loaded only when a checkpoint or controller is read or written)

    if isinstance(x, torch.Tensor) or (type(x) in PLAIN_TYPES):
        return
    if type(x) is dict:
        for k, v in x.items():
            check_plain(k, f"{where}: the key {k!r}")
            check_plain(v, f"{where}[{k!r}]")
        return
    if type(x) in (list, tuple, set):
        for i, v in enumerate(x):
            check_plain(v, f"{where}[{i}]")
        return
    raise TypeError(
        f"{where} is a {type(x).__module__}.{type(x).__qualname__}: a checkpoint holds only "
        "tensors and plain containers (dict, list, tuple, str, int, float, bool, None)"
    )


class RunDir:
    """One run's directory: progress rows, checkpoints, results, the lock."""

    def __init__(self, path):
        self.path = Path(path)
        self._lock = None  # its DirLock while this RunDir holds the run

    # ---- files
    @property
    def config_path(self):
        return self.path / "config.json"

    @property
    def progress_path(self):
        return self.path / "progress.csv"

    @property
    def summary_path(self):
        return self.path / "summary.json"

    @property
    def ckpt_dir(self):
        return self.path / "checkpoints"

    def is_finished(self) -> bool:
        if not self.summary_path.exists():
            return False
        try:
            summary = json.loads(self.summary_path.read_text())
        except (OSError, ValueError):  # (the runner names a damaged summary: runner.check_run_dir)
            return False
        return isinstance(summary, dict) and summary.get("status") == "finished"

    # ---- lock
    def lock(self) -> None:
        """Take the run's lock (:class:`~cuco_bench.locks.DirLock`), or raise ``LockedError`` naming the
        runner that holds it."""
        if self._lock is None:
            self._lock = DirLock(self.path)
        self._lock.acquire()

    def unlock(self) -> None:
        """Release the lock this RunDir took."""
        if self._lock is not None:
            self._lock.release()

    # ---- progress
    def read_progress(self) -> list[dict]:
        """The progress rows; a damaged log is a one-line ``ValueError`` naming it."""
        if not self.progress_path.exists():
            return []
        try:
            with open(self.progress_path, newline="") as f:
                rows = list(csv.DictReader(f))
        except (OSError, csv.Error, UnicodeDecodeError) as exc:
            raise UserError(
                f"progress log {str(self.progress_path)!r} could not be read ({exc.__class__.__name__}): damaged?"
            ) from None
        for i, r in enumerate(rows):
            if None in r:
                why = "has extra fields"
            elif not r.get("env_steps"):
                why = "has no env_steps"
            elif not _is_number(r["env_steps"]):
                why = f"has env_steps {r['env_steps']!r}, not a number"
            else:
                continue
            raise UserError(f"progress log {str(self.progress_path)!r} is damaged: row {i + 1} {why}")
        return rows

    def write_progress(self, rows: list[dict]) -> None:
        """Rewrite the whole progress log atomically (it is small), so it never holds a torn row."""
        keys: list = []
        for r in rows:
            keys += [k for k in r if k not in keys]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_value(r.get(k)) for k in keys})
        atomic_write_bytes(self.progress_path, buf.getvalue().encode())

    # ---- checkpoints
    def save_checkpoint(self, step: int, payload: dict, run_id: str) -> Path:
        """Write ``payload`` (tensors and plain containers only: see :func:`check_plain`) as checkpoint
        ``step``, with its checksum; keep the last :data:`KEEP_CHECKPOINTS`. ``run_id``: the run's
        :func:`run_identity`, kept in the checkpoint with its step."""
        import torch  # (import cost: loaded only when a checkpoint is read or written)

        check_plain(payload, "checkpoint")
        identity = {"run": str(run_id), "step": int(step)}
        buf = io.BytesIO()
        torch.save({"format": CHECKPOINT_FORMAT, "identity": identity, **payload}, buf)
        data = buf.getvalue()
        path = self.ckpt_dir / f"ckpt-{step:06d}.pt"
        # the checksum first: a checkpoint file is there only once its checksum is, so a run killed
        # between the two writes (SIGKILL, power) leaves no checkpoint that reads as damaged
        atomic_write_bytes(path.with_suffix(".sha256"), hashlib.sha256(data).hexdigest().encode())
        atomic_write_bytes(path, data)
        previous = self.ckpt_dir / "previous"
        for old in sorted(self.ckpt_dir.glob("ckpt-*.pt"), key=_step_of_key):
            if old != path:  # each older one moves, its checksum first, as it was written
                previous.mkdir(exist_ok=True)
                if old.with_suffix(".sha256").exists():
                    os.replace(old.with_suffix(".sha256"), previous / old.with_suffix(".sha256").name)
                os.replace(old, previous / old.name)
        for old in self.checkpoints()[:-KEEP_CHECKPOINTS]:
            old.unlink(missing_ok=True)
            old.with_suffix(".sha256").unlink(missing_ok=True)
        return path

    def checkpoints(self) -> list[Path]:
        """The run's checkpoints, oldest first: the previous ones (checkpoints/previous/), then the last."""
        if not self.ckpt_dir.exists():
            return []
        return sorted([*self.ckpt_dir.glob("previous/ckpt-*.pt"), *self.ckpt_dir.glob("ckpt-*.pt")], key=_step_of_key)

    def clear_checkpoints(self) -> None:
        """Delete every checkpoint and its checksum, and the checkpoint folder once empty (a run started
        over, or finished)."""
        if self.ckpt_dir.exists():
            for folder in (self.ckpt_dir / "previous", self.ckpt_dir):
                for path in [*folder.glob("ckpt-*.pt"), *folder.glob("ckpt-*.sha256")]:
                    path.unlink(missing_ok=True)
                try:
                    folder.rmdir()
                except OSError:  # something else lives there (or it is not there): leave it
                    pass

    def load_latest_checkpoint(self, warn=print, run_id: str | None = None, required: bool = False):
        """The newest intact checkpoint's payload (newest first; a damaged one is reported and skipped).

        Read with ``weights_only=True``: a checkpoint holding anything but tensors and plain containers
        (a crafted one, even with a matching checksum), or without its identity, is reported as damaged and
        never run. With ``run_id`` (the run's :func:`run_identity`), a checkpoint of another run, or one
        whose step is not its file's, is reported and skipped too. None when there is
        no checkpoint; when there are some but none can be used, None, or with ``required`` a one-line
        ``ValueError`` naming them (a resumed run must not start over without a word)."""
        import torch  # (import cost: loaded only when a checkpoint is read or written)

        found, problems = self.checkpoints(), []
        for i, path in enumerate(reversed(found)):
            data = path.read_bytes()
            digest = path.with_suffix(".sha256")
            problem = None
            if not digest.exists():
                problem = "is damaged: its checksum file is missing"
            elif hashlib.sha256(data).hexdigest() != digest.read_text().strip():
                problem = "is damaged: its checksum does not match (corrupted or half-written)"
            else:
                try:
                    payload = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
                except Exception as exc:
                    problem = (
                        f"is damaged: it cannot be read ({exc.__class__.__name__}): not a cuco-bench "
                        "checkpoint, or it holds more than tensors and plain data"
                    )
                else:
                    newer = (
                        newer_format(payload.get("format"), CHECKPOINT_FORMAT) if isinstance(payload, dict) else None
                    )
                    if newer:
                        problem = f"was {newer}"
                    elif isinstance(payload, dict) and payload.get("format") == CHECKPOINT_FORMAT:
                        problem = _identity_problem(payload.get("identity"), path, run_id)
                        if problem is None:
                            return {k: v for k, v in payload.items() if k not in ("format", "identity")}
                    else:
                        problem = "is damaged: it is not a cuco-bench checkpoint"
            problems.append((path, problem))
            older = "falling back to the previous one" if i + 1 < len(found) else "no older checkpoint is left"
            warn(f"checkpoint {path} {problem}; {older}")
        if required and problems:
            why = "; ".join(f"{p.name} {what}" for p, what in reversed(problems))
            raise UserError(
                f"none of its checkpoints can be read, so run {self.path} cannot resume (in "
                f"{self.ckpt_dir}: {why}); restore them (e.g. from git), or start the run over "
                "with --restart"
            )
        return None


def _step_of(path: Path):
    """The step in a checkpoint's name ``ckpt-<step>.pt`` (None if it has none)."""
    _, _, digits = path.stem.partition("-")
    return int(digits) if digits.isdigit() else None


def _step_of_key(path: Path):
    """Checkpoints in the order of their steps (a name without one first), then of their paths."""
    step = _step_of(path)
    return (-1 if step is None else step, str(path))


def _identity_problem(identity, path: Path, run_id):
    """Why a checkpoint's ``identity`` ({"run": run_identity, "step": step}) is not that of checkpoint
    ``path`` of the run ``run_id``; None if it is."""
    if not isinstance(identity, dict) or not isinstance(identity.get("run"), str):
        return "is damaged: its identity is not a cuco-bench checkpoint's"
    if identity.get("step") != _step_of(path):
        return (
            f"is misplaced: it holds step {identity.get('step')!r} of its run, not the step its name says "
            "(renamed or copied?)"
        )
    if run_id is not None and identity["run"] != run_id:
        return (
            "is another run's: its run's task, algorithm, seed, scale, budget or settings are not this "
            "run's config.json's"
        )
    return None


IDENTITY_KEYS = ("task", "algo", "seed", "scale", "budget", "algo_config")


def run_identity(config: dict) -> str:
    """The identity a run's checkpoints carry: a hash of its config.json's task, algorithm, seed, scale,
    budget and algorithm settings (``config``: what config.json holds, or will)."""
    plain = json.dumps({k: jsonable(config.get(k)) for k in IDENTITY_KEYS}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(plain.encode()).hexdigest()


def _is_number(x) -> bool:
    try:
        float(x)
        return True
    except (TypeError, ValueError):
        return False


def read_json(path, what: str = "file", keys=(), reads: str = ""):
    """The JSON object in ``path``; a file that is missing, unreadable, not JSON, not an object or
    lacking one of ``keys``, or (``reads``: the format this reader reads) of a newer format, is a
    one-line ``ValueError`` naming it."""
    name = f"{what} {str(path)!r}"
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise UserError(f"{name} does not exist") from None
    except OSError as exc:
        raise UserError(f"{name} could not be read: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        where = f"{exc.msg}, line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else "not text"
        raise UserError(f"{name} is damaged: not valid JSON ({where})") from None
    if not isinstance(data, dict):
        raise UserError(f"{name} is damaged: not a JSON object")
    if reads:
        check_format(data.get("format"), reads, name)
    missing = [k for k in keys if k not in data]
    if missing:
        raise UserError(f"{name} is damaged: it has no {', '.join(missing)}")
    return data


NPY_MAGIC = b"\x93NUMPY"  # how every file numpy.save writes begins


def is_npy_file(path) -> bool:
    """Whether ``path`` begins as a ``.npy`` file does (numpy.load would read any other file as a pickle,
    and refuse it with advice about ``allow_pickle``); an ``OSError`` if it cannot be read."""
    with open(path, "rb") as f:
        return f.read(len(NPY_MAGIC)) == NPY_MAGIC


CONFIG_KEYS = ("task", "algo", "seed", "scale", "budget")
# what the reports compute with: a summary where one is not a number is damaged (None: not measured)
SUMMARY_NUMBERS = (
    "final_score",
    "best_train_score",
    "env_steps",
    "budget",
    "overshoot",
    "units",
    "largest_unit",
    "steps",
    "wall_time",
)


def check_numbers(data: dict, keys, name: str) -> None:
    """A one-line ``ValueError`` naming ``name`` and the key if one of ``keys`` in ``data`` holds
    something other than a number (or None). A number written as a string (``best_train_score`` of
    runs resumed after their last step, before that was fixed) becomes the number, in ``data``."""
    for k in keys:
        v = data.get(k)
        if isinstance(v, str) and _is_number(v):
            data[k] = v = float(v)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise UserError(f"{name} is damaged: its {k} is {v!r}, not a number")


def _csv_value(v):
    if isinstance(v, (list, tuple, np.ndarray)):
        return json.dumps(jsonable(v))
    if isinstance(v, float) and not np.isfinite(v):
        return ""
    return v
