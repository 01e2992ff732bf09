"""A job's outcome: how its run ended this time (finished, skipped, paused, or why not), as a typed
value for the caller and as the run directory's ``outcome.json`` for whoever reads the run later (the
campaign's queue reads it there, not from the runner's output)."""

from __future__ import annotations

import dataclasses
import enum
import json
from pathlib import Path

from .atomic import atomic_write_json

OUTCOME_FILE = "outcome.json"
OUTCOME_FORMAT = "cuco-bench-outcome/1"


class Status(str, enum.Enum):  # noqa: UP042 (enum.StrEnum is Python 3.11's; the project runs on 3.10)
    """What became of a job. A ``str``: ``Status.FINISHED == "finished"``."""

    FINISHED = "finished"  # the run reached its end: summary.json holds its final score
    SKIPPED = "skipped (finished)"  # it had finished before: nothing ran
    PAUSED = "paused"  # it stopped, checkpointed and unfinished, at its stop-after step
    ERROR = "error"  # the user's mistake (settings, a damaged file): one line says what
    LOCKED = "locked"  # another runner holds the run
    FAILED = "failed"  # a bug (cuco-bench's or a plugin's): its traceback is in error.txt

    def __str__(self) -> str:
        return self.value


@dataclasses.dataclass(frozen=True)
class Outcome:
    job: str  # task/algo/seed-N
    status: Status
    run_dir: str
    final_score: float | None = None  # FINISHED
    step: int | None = None  # PAUSED: the step it stopped after
    message: str = ""  # ERROR, LOCKED, FAILED: what went wrong
    traceback: str = ""  # FAILED

    @property
    def ok(self) -> bool:
        """Whether the job did what it was asked (a pause at its stop-after step included)."""
        return self.status in (Status.FINISHED, Status.SKIPPED, Status.PAUSED)

    @property
    def text(self) -> str:
        """The status as the outcome line says it: ``paused at step 300``, ``finished``, ..."""
        return f"paused at step {self.step}" if self.status is Status.PAUSED else self.status.value

    def line(self) -> str:
        """``walker/ga/seed-0: finished, final score 1.2345`` (what ``cuco-bench run`` prints per job)."""
        out = f"{self.job}: {self.text}"
        if self.final_score is not None:
            out += f", final score {self.final_score:.4f}"
        if self.message:
            out += f": {self.message}"
        return out

    def write(self) -> None:
        """Record the outcome as the run directory's ``outcome.json`` (atomically)."""
        record = {k: v for k, v in dataclasses.asdict(self).items() if v not in (None, "")}
        atomic_write_json(Path(self.run_dir) / OUTCOME_FILE, {"format": OUTCOME_FORMAT, **record})

    @classmethod
    def read(cls, run_dir) -> Outcome | None:
        """The outcome recorded in ``run_dir``; None if there is none, or it cannot be read."""
        try:
            data = json.loads((Path(run_dir) / OUTCOME_FILE).read_text())
            fields = {f.name for f in dataclasses.fields(cls)}
            return cls(**{**{k: v for k, v in data.items() if k in fields}, "status": Status(data["status"])})
        except (OSError, ValueError, TypeError, KeyError):
            return None
