"""Checking a config's values against their valid ranges: shared by the algorithms' configs and PPO's."""

from __future__ import annotations


def check_settings(obj, limits: dict, choices: dict) -> None:
    """ValueError naming the first setting of ``obj`` outside its range (``limits``: name -> (low, high),
    either None for unbounded, both inclusive) or not among its ``choices`` (name -> allowed values)."""
    for name, (low, high) in limits.items():
        v = getattr(obj, name)
        if (low is not None and v < low) or (high is not None and v > high) or v != v:
            rng = (f"between {low} and {high}" if low is not None and high is not None
                   else f">= {low}" if low is not None else f"<= {high}")
            raise ValueError(f"setting {name!r} must be {rng}, got {v!r}")
    for name, allowed in choices.items():
        v = getattr(obj, name)
        if v not in allowed:
            raise ValueError(f"setting {name!r} must be one of {', '.join(map(str, allowed))}, got {v!r}")
