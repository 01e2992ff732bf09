"""The one base of every config, an algorithm's and PPO's: presets per scale, ``--set KEY=VALUE``
overrides parsed to each field's type, valid ranges, and the plain dict a run's config.json holds.

A config is a dataclass derived from :class:`Settings` whose fields all have defaults (the paper's
values). ``LIMITS`` (name -> (low, high), either None for unbounded, both inclusive) and ``CHOICES``
(name -> allowed values) give the valid values, gathered over the class's bases; every config built
from a preset, from overrides or from a dict is checked against them.
"""

from __future__ import annotations

import dataclasses
import inspect
import io
import math
import re
import tokenize
import typing

from .errors import UserError
from .registry import algorithm_name, lookup_key
from .scales import check_scale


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
                raise UserError(
                    f"{type(self).__name__} has no setting {key!r}; valid settings: {', '.join(sorted(names))}"
                )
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
            rng = (
                f"between {low} and {high}"
                if low is not None and high is not None
                else f">= {low}"
                if low is not None
                else f"<= {high}"
            )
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
                raw = [
                    int(x) if x.strip().lstrip("-").isdigit() else float(x)
                    for x in raw.strip("()[] ").split(",")
                    if x.strip()
                ]
            return tuple(raw)
    except (TypeError, ValueError) as exc:
        if str(exc).startswith("setting "):
            raise
        name = getattr(typ, "__name__", str(typ))
        raise UserError(f"setting {key!r} needs a value of type {name}, got {raw!r}") from None
    return raw


# ---- what each setting means: the comment on its line in the config's class ----------------------------
def field_comments(cls) -> dict:
    """Field name -> its meaning, for every field of the config class ``cls``: the comment at the end of
    the line that declares the field (in the class of ``cls``'s bases that declares it, the nearest
    first), else the first sentence of the comment lines right above that line. That one rule documents
    every built-in config; a field with neither means "" (and ``tests/test_settings.py`` fails)."""
    out: dict = {}
    for klass in cls.__mro__:
        own = klass.__dict__.get("__annotations__", {})
        if not own or not dataclasses.is_dataclass(klass):
            continue
        try:
            source = inspect.getsource(klass)
        except (OSError, TypeError):  # a class made at run time: no source to read
            continue
        lines = source.splitlines()
        # line number -> (is the comment after code on its line, its text)
        comments = {
            tok.start[0]: (bool(tok.line[: tok.start[1]].strip()), tok.string.lstrip("#").strip())
            for tok in tokenize.generate_tokens(io.StringIO(source).readline)
            if tok.type == tokenize.COMMENT
        }
        head = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("class "))  # after decorators
        body = next(len(ln) - len(ln.lstrip()) for ln in lines[head + 1 :] if ln.strip())  # the body's indent
        for row, line in enumerate(lines, start=1):
            m = re.match(r"(\s*)(\w+)\s*:", line)
            if not m or len(m.group(1)) != body or m.group(2) not in own or m.group(2) in out:
                continue
            after, text = comments.get(row, (False, ""))
            if not after:  # the comment block right above the line, up to its first sentence's end
                block, r = [], row - 1
                while r in comments and not comments[r][0]:
                    block.insert(0, comments[r][1])
                    r -= 1
                text = " ".join(block).split(". ")[0].rstrip(".")
            out[m.group(2)] = text
    return {f.name: out.get(f.name, "") for f in dataclasses.fields(cls)}


def gathered(cls, attr: str) -> dict:
    """``LIMITS`` or ``CHOICES`` of a config class gathered over its bases (the nearest wins)."""
    out: dict = {}
    for klass in reversed(cls.__mro__):
        out.update(klass.__dict__.get(attr, {}))
    return out


def describe_settings(cls, scale: str) -> list[dict]:
    """One row per setting of the config class ``cls``: name, type, its value in ``preset(scale)``, the
    valid values (range or choices) and its meaning (:func:`field_comments`)."""
    preset = cls.preset(scale)
    hints = typing.get_type_hints(cls)
    limits, choices, meaning = gathered(cls, "LIMITS"), gathered(cls, "CHOICES"), field_comments(cls)
    rows = []
    for f in dataclasses.fields(cls):
        typ = hints.get(f.name, f.type)
        tname = getattr(typ, "__name__", None) or str(typ).replace("typing.", "")
        valid = ""
        if f.name in choices:
            valid = "|".join(map(str, choices[f.name]))
        elif f.name in limits:
            low, high = limits[f.name]
            valid = f"[{'' if low is None else low}, {'' if high is None else high}]".replace("[, ", "(-inf, ")
            valid = valid.replace(", ]", ", inf)")
        rows.append(
            {
                "name": f.name,
                "type": tname,
                "default": getattr(preset, f.name),
                "valid": valid,
                "meaning": meaning.get(f.name, ""),
            }
        )
    return rows


# ---- --set of a run of several algorithms -------------------------------------------------------------
def split_overrides(algos: dict, pairs: dict, scale: str) -> dict:
    """``--set`` pairs as each algorithm's own: ``algos`` is name -> class, in the run's order; a key
    ``NAME.KEY`` (``cuco.lr``, ``cuco+corrected.adam_eps``) applies to the algorithm NAME of the run only,
    a plain ``KEY`` to every algorithm of the run, so it must be a setting of each. Returns name ->
    {KEY: value}, each checked against its algorithm's config at ``scale`` (UserError: one line)."""
    by_key = {lookup_key(n): n for n in algos}
    own: dict = {n: {} for n in algos}
    plain: dict = {}
    for key, value in dict(pairs).items():
        scope, dot, rest = str(key).partition(".")
        if dot and scope:
            target = by_key.get(lookup_key(scope))
            if target is None:
                try:
                    known = algorithm_name(scope)
                except ValueError:
                    known = None
                if known is not None:
                    raise UserError(f"--set {key}: {known} is not an algorithm of this run ({', '.join(algos)})")
            else:
                if not rest:
                    raise UserError(f"--set {key}: give a setting after '{scope}.'")
                own[target][rest] = value
                continue
        plain[key] = value
    for key in plain:
        lacking = [n for n, cls in algos.items() if key not in {f.name for f in dataclasses.fields(cls.Config)}]
        if lacking and len(lacking) < len(algos):
            having = [n for n in algos if n not in lacking]
            raise UserError(
                f"--set {key}: {', '.join(lacking)} {'has' if len(lacking) == 1 else 'have'} no "
                f"setting {key!r} ({', '.join(having)} {'has' if len(having) == 1 else 'have'}); "
                f"give it to one algorithm as --set {having[0]}.{key}=..."
            )
    out = {}
    for n, cls in algos.items():
        mine = {**plain, **own[n]}
        try:
            cls.Config.preset(scale).with_overrides(mine)
        except ValueError as exc:
            raise UserError(f"{exc} (cuco-bench algorithms {n} --scale {scale} lists them)") from None
        out[n] = mine
    return out
