"""The one base of every config, an algorithm's and PPO's: presets per scale, ``--set KEY=VALUE``
overrides parsed to each field's type, valid ranges, and the plain dict a run's config.json holds.

A config is a dataclass derived from :class:`Settings` whose fields all have defaults (the paper's
values). ``LIMITS`` (name -> (low, high), either None for unbounded, both inclusive) and ``CHOICES``
(name -> allowed values) give the valid values, gathered over the class's bases; every config built
from a preset, from overrides or from a dict is checked against them.
"""

from __future__ import annotations

import dataclasses
import math
import typing

from .scales import check_scale
from .errors import UserError


class Settings:
    LIMITS: typing.ClassVar[dict] = {}
    CHOICES: typing.ClassVar[dict] = {}

    @classmethod
    def preset(cls, scale: str):
        """The settings for a scale (:mod:`cuco_bench.scales`); ``paper`` is the dataclass defaults."""
        check_scale(scale)
        return cls()

    def validate(self):
        """``self``, or a ``ValueError`` naming the first setting outside its range or choices."""
        limits, choices = {}, {}
        for cls in reversed(type(self).__mro__):
            limits.update(cls.__dict__.get("LIMITS", {}))
            choices.update(cls.__dict__.get("CHOICES", {}))
        check_settings(self, limits, choices)
        return self

    def with_overrides(self, pairs: dict):
        """A copy with ``key -> value`` overrides (strings from the command line are parsed to the
        field's type), checked; a ``ValueError`` naming an unknown key and the valid ones."""
        names = {f.name for f in dataclasses.fields(self)}
        hints = typing.get_type_hints(type(self))
        out = {}
        for key, raw in dict(pairs).items():
            if key not in names:
                raise UserError(f"{type(self).__name__} has no setting {key!r}; valid settings: "
                                f"{', '.join(sorted(names))}")
            out[key] = coerce(key, raw, hints.get(key, type(getattr(self, key))))
        return dataclasses.replace(self, **out).validate()

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict):
        """The inverse of :meth:`to_dict` (checked as overrides of the defaults are)."""
        return cls().with_overrides(d)


def check_settings(obj, limits: dict, choices: dict) -> None:
    """ValueError naming the first setting of ``obj`` outside its range (``limits``) or not among its
    ``choices``."""
    for name, (low, high) in limits.items():
        v = getattr(obj, name)
        if (low is not None and v < low) or (high is not None and v > high) or v != v:
            rng = (f"between {low} and {high}" if low is not None and high is not None
                   else f">= {low}" if low is not None else f"<= {high}")
            raise UserError(f"setting {name!r} must be {rng}, got {v!r}")
    for name, allowed in choices.items():
        v = getattr(obj, name)
        if v not in allowed:
            raise UserError(f"setting {name!r} must be one of {', '.join(map(str, allowed))}, got {v!r}")


def coerce(key, raw, typ):
    """Parse ``raw`` (a string from the command line, or a value) to ``typ``; ValueError names what was
    expected."""
    origin = typing.get_origin(typ)
    if origin is typing.Union or str(origin) == "types.UnionType":
        args = [a for a in typing.get_args(typ) if a is not type(None)]
        if raw is None or (isinstance(raw, str) and raw.lower() in ("none", "null")):
            return None
        typ = args[0]
    try:
        if typ is bool:
            if isinstance(raw, bool):
                return raw
            if str(raw).lower() in ("true", "1", "yes"):
                return True
            if str(raw).lower() in ("false", "0", "no"):
                return False
            raise ValueError
        if typ is int:
            if isinstance(raw, bool):
                raise ValueError
            f = float(raw)
            if not f.is_integer():
                raise ValueError
            return int(f)
        if typ is float:
            if isinstance(raw, bool):
                raise ValueError
            v = float(raw)
            if not math.isfinite(v):  # nan, inf: no setting is meant to be either
                raise UserError(f"setting {key!r} needs a finite number, got {raw!r}")
            return v
        if typ is str:
            return str(raw)
        if typing.get_origin(typ) is tuple or typ is tuple:
            if isinstance(raw, str):
                raw = [int(x) if x.strip().lstrip("-").isdigit() else float(x)
                       for x in raw.strip("()[] ").split(",") if x.strip()]
            return tuple(raw)
    except (TypeError, ValueError) as exc:
        if str(exc).startswith("setting "):
            raise
        name = getattr(typ, "__name__", str(typ))
        raise UserError(f"setting {key!r} needs a value of type {name}, got {raw!r}") from None
    return raw
