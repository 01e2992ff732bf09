"""Where the networks learn: ``--device auto|cpu|cuda`` (``cuda:N`` for one GPU of several).

Policies, their rollout inference and PPO's updates run on the device; the simulator always runs on
the CPU, and what crosses over each environment step is one batch of observations in and one of
actions out. On the CPU a run gives the same numbers every time (and resumes exactly); on a GPU it is
seeded the same way but GPU kernels do not promise bit-identical sums, so its numbers are the run's
own. A checkpoint written on one device resumes on any other (tensors are read onto the CPU first).
"""

from __future__ import annotations

import torch

from ..errors import UserError

DEVICES = ("auto", "cpu", "cuda")


def resolve_device(name="cpu") -> torch.device:
    """``"auto"`` (a GPU if torch sees one, else the CPU), ``"cpu"``, ``"cuda"`` or ``"cuda:N"`` as a
    :class:`torch.device`; a ``ValueError`` of one line for anything else or a GPU that is not there."""
    if isinstance(name, torch.device):
        name = str(name)
    text = str(name).strip().lower()
    base, _, index = text.partition(":")
    if base not in DEVICES or (index and (base != "cuda" or not index.isdigit())):
        raise UserError(f"device {name!r} is not valid; valid devices: auto, cpu, cuda, cuda:N")
    if base == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if base == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise UserError(
            f"device {name!r}: torch {torch.__version__} sees no CUDA GPU on this machine; "
            "use --device cpu (or auto, which takes a GPU only when there is one)"
        )
    if index and int(index) >= torch.cuda.device_count():
        raise UserError(
            f"device {name!r}: this machine has {torch.cuda.device_count()} GPU(s), "
            f"cuda:0 to cuda:{torch.cuda.device_count() - 1}"
        )
    return torch.device(text)
