"""The queue file: one run per line, parsed and checked."""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from .. import registry
from ..errors import UserError
from ..registry import task_name
from ..scales import check_scale
from ..store import QUEUE_FORMAT, check_format, run_dir

LINE_FORMAT = "TASK ALGO SEED [stop-after=N] [scale=S] [results=SUBDIR] [order=file] [KEY=VALUE ...]"


DEFAULT_SCALE = "paper"


CHECKPOINT_INTERVAL = 600  # seconds between a queued run's checkpoints


@dataclass(frozen=True)
class Entry:
    """One line of a queue: a run (task, algorithm, seed, scale), how far to take it, its settings."""

    line: int  # its line number in the file (1-based)
    task: str  # the task's short name (walker)
    algo: str  # the registered algorithm name, or an unregistered ``base+variant`` as written
    seed: int
    scale: str = DEFAULT_SCALE
    stop_after: int = 0  # 0: to the end of the budget
    sets: tuple = ()  # ((key, value), ...): --set KEY=VALUE, in the line's order
    text: str = field(default="", compare=False)  # the line as written, without its comment
    subdir: str = ""  # results=SUBDIR: its results folder under the queue's (a run kept apart)
    file_order: bool = False  # order=file: started or not, the run waits for the entries above it

    @property
    def key(self) -> str:
        """What the runner calls the run: ``walker/cuco/seed-0``."""
        return f"{self.task}/{self.algo}/seed-{self.seed}"

    @property
    def ident(self) -> str:
        """The entry, independent of its line number (how the scheduler remembers a failed one)."""
        extra = "".join(f" {k}={v}" for k, v in self.sets)
        return (
            f"{self.subdir + '/' if self.subdir else ''}{self.scale}/{self.key}"
            + (f" stop-after={self.stop_after}" if self.stop_after else "")
            + extra
        )

    def root(self, results) -> Path:
        """The results folder of its run: the queue's, or ``results=SUBDIR`` under it."""
        return Path(results) / self.subdir if self.subdir else Path(results)

    def path(self, results) -> Path:
        return run_dir(self.root(results), self.scale, self.task, self.algo, self.seed)

    def command(self, results, log: str = "") -> list[str]:
        """The ``cuco-bench run`` command line that runs this entry."""
        cmd = [
            sys.executable,
            "-m",
            "cuco_bench",
            "run",
            "--algo",
            self.algo,
            "--task",
            self.task,
            "--seeds",
            str(self.seed),
            "--scale",
            self.scale,
            "--results",
            str(self.root(results)),
            "--resume",
            "--jobs",
            "1",
            "--workers",
            "1",
            "--no-progress",
            "--checkpoint-interval",
            str(CHECKPOINT_INTERVAL),
            "--drop-checkpoints",
        ]  # (a finished run is committed without them)
        if log:
            cmd += ["--log", str(log)]
        for k, v in self.sets:
            cmd += ["--set", f"{k}={v}"]
        if self.stop_after:
            cmd += ["--stop-after", str(self.stop_after)]
        return cmd


def parse_queue(path) -> list[Entry]:
    """The entries of the queue file ``path``, every line checked: a one-line ``UserError`` naming the
    file, the line and what would be valid for the first bad one."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise UserError(f"queue {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"queue {str(path)!r} could not be read ({getattr(exc, 'strerror', None) or exc})") from None
    return parse_queue_text(text, str(path))


def parse_queue_text(text: str, name: str = "queue") -> list[Entry]:
    """The entries of a queue's text (see :func:`parse_queue`). Its first line may state its format as a
    comment, ``# cuco-bench-queue/1``; a queue without one is of format 1."""
    first = text.lstrip().split("\n", 1)[0]
    tag = re.fullmatch(r"#\s*(cuco-bench-queue/\S+)\s*", first)
    if tag:
        check_format(tag.group(1), QUEUE_FORMAT, f"queue {name!r}")
    entries = []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if line:
            try:
                entries.append(parse_line(line, n))
            except UserError as exc:  # (a plain ValueError is a bug: its traceback)
                raise UserError(f"queue {name!r}, line {n} ({line!r}): {exc}") from None
    return entries


def repeated_lines(entries: list[Entry]) -> list[str]:
    """A note for each entry that repeats an earlier one (the same run, stop-after and settings): one run,
    which goes once, at the first line's place. A run listed again with another stop-after is not a
    repeat: the later line takes it further."""
    first, notes = {}, []
    for e in entries:
        if e.ident in first:
            notes.append(f"line {e.line} repeats line {first[e.ident]} ({e.text or e.ident}): one run, run once")
        else:
            first[e.ident] = e.line
    return notes


def parse_line(line: str, n: int = 0) -> Entry:
    """One queue line (without its comment) as an :class:`Entry`; ``UserError`` saying what is wrong."""
    fields = line.split()
    if len(fields) < 3 or any("=" in f for f in fields[:3]):
        raise UserError(f"a line is {LINE_FORMAT}")
    task_text, algo_name, seed_text = fields[:3]
    task = task_name(task_text)
    if not re.fullmatch(r"\d+", seed_text):
        raise UserError(f"bad seed {seed_text!r}: a whole number >= 0 (a line is {LINE_FORMAT})")
    scale, stop_after, sets, subdir, file_order = DEFAULT_SCALE, 0, {}, "", False
    for item in fields[3:]:
        key, eq, value = item.partition("=")
        if not eq or not key or not value:
            raise UserError(
                f"{item!r} is not KEY=VALUE: after TASK ALGO SEED come stop-after=N, scale=S "
                "or algorithm settings KEY=VALUE"
            )
        if key == "stop-after":
            if not re.fullmatch(r"\d+", value) or int(value) < 1:
                raise UserError(f"bad stop-after={value}: a number of steps >= 1")
            stop_after = int(value)
        elif key == "scale":
            scale = check_scale(value)
        elif key == "results":
            parts = Path(value).parts
            if Path(value).is_absolute() or ".." in parts or not re.fullmatch(r"[A-Za-z0-9_./-]+", value):
                raise UserError(f"bad results={value}: a folder under the queue's, e.g. results=study")
            subdir = str(Path(value))
        elif key == "order":
            if value not in ("file", "started-first"):
                raise UserError(
                    f"bad order={value}: order=file (a started run keeps its place in the file) "
                    "or order=started-first (the default)"
                )
            file_order = value == "file"
        elif key in ("task", "algo", "seed", "seeds", "stop_after"):
            raise UserError(f"{key}= is not a setting: a line is {LINE_FORMAT}")
        elif key in sets:
            raise UserError(f"{key} is set twice")
        else:
            sets[key] = value
    algo, cls = _algorithm(algo_name)
    cls.Config.preset(scale).with_overrides(sets)  # an unknown or bad setting: UserError naming the valid ones
    return Entry(n, task, algo, int(seed_text), scale, stop_after, tuple(sets.items()), line, subdir, file_order)


def _algorithm(name: str):
    """``(name, class)``: the registered name and its class. A ``base+variant`` is resolved by the
    registry as any name; where the registry knows no variants at all (an algorithm class without a
    ``variants`` attribute), the name is passed through as written (with the base's registered name)
    with the base's class: the entry's run then fails in its own process, with the runner's message,
    and the rest of the queue goes on."""
    try:
        cls = registry.resolve_algorithm(name)
        return registry.algorithm_name(name), cls
    except ValueError:
        base, plus, variant = name.partition("+")
        if not plus:
            raise
        cls = registry.resolve_algorithm(base)  # an unknown base: the registry's message with the valid names
        if hasattr(cls, "variants") or not re.fullmatch(r"[A-Za-z0-9_-]+", variant):
            raise  # the registry's own message: the variants it knows
        return f"{registry.algorithm_name(base)}+{variant.lower()}", cls
