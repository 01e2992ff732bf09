"""Registries of tasks and algorithms: the in-repo ones plus third-party entry points.

Tasks answer to their gymnasium id (``cuco_bench/Walker-v0``), their map name (``Walker-v0``), their
class name (``PlatformJumper``) and their short name (``platform_jumper``), case-insensitively.
Third-party tasks are classes derived from :class:`cuco_bench.envs.VoxelTaskEnv`, declared under the
entry point group ``cuco_bench.tasks`` as ``short_name = "package.module:Class"``.
"""

from __future__ import annotations

import importlib
import re
from functools import lru_cache
from importlib.metadata import entry_points

from .errors import UserError

IN_REPO_TASKS = {
    "walker": "tasks.walker:Walker",
    "pusher": "tasks.pusher:Pusher",
    "up_stepper": "tasks.up_stepper:UpStepper",
    "jumper": "tasks.jumper:Jumper",
    "platform_jumper": "tasks.platform_jumper:PlatformJumper",
    "thrower": "tasks.thrower:Thrower",
    "climber": "tasks.climber:Climber",
    "lifter": "tasks.lifter:Lifter",
}
NAMESPACE = "cuco_bench"

# algorithm name -> "module:Class"; third parties add theirs under the entry point group
# ``cuco_bench.algorithms`` (name = "package.module:Class")
IN_REPO_ALGORITHMS = {
    "random-search": "algorithms.random_search:RandomSearch",
    "ga": "algorithms.ga:GA",
    "cppn_neat": "algorithms.cppn_neat:CPPNNEAT",
    "bo": "algorithms.bo:BO",
    "cuco": "algorithms.cuco:CuCo",
    "cuco-ncu": "algorithms.cuco:CuCoNCU",
    "cuco-nat": "algorithms.cuco:CuCoNAT",
    "cuco-nim": "algorithms.cuco:CuCoNIM",
    "cuco-nid": "algorithms.cuco:CuCoNID",
    "cuco-nic": "algorithms.cuco:CuCoNIC",
    "cuco-nidc": "algorithms.cuco:CuCoNIDC",
    "cuco-cppn": "algorithms.cuco:CuCoCPPN",
}


def _load(spec: str):
    module, _, attr = spec.partition(":")
    return getattr(importlib.import_module(module), attr)


def short_name(class_name: str) -> str:
    """``PlatformJumper`` -> ``platform_jumper``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", class_name).lower()


def _specs(in_repo: dict, group: str) -> dict:
    """Name -> "module:Class": the in-repo entries first, then the entry points of ``group``."""
    specs = dict(in_repo)
    for ep in entry_points(group=group):
        specs.setdefault(ep.name, ep.value)
    return specs


@lru_cache(maxsize=None)
def task_specs() -> dict:
    """Short name -> "module:Class" for every known task."""
    return _specs(IN_REPO_TASKS, "cuco_bench.tasks")


def task_names() -> list[str]:
    return list(task_specs())


def resolve_task(name):
    """The task class for any of its names, case-insensitively, with or without its version (its
    own: ``walker-v0``, not ``walker-v9``); ``ValueError`` naming the valid ones otherwise."""
    if isinstance(name, type):
        return name
    key = str(name).strip()
    if key.lower().startswith(NAMESPACE + "/"):
        key = key[len(NAMESPACE) + 1:]
    m = re.search(r"-[vV](\d+)$", key)
    version = None
    if m:
        key, version = key[:m.start()], int(m.group(1))
    specs = task_specs()
    flat = {k.replace("_", "").lower(): k for k in specs}  # walker, platformjumper, ...
    short = flat.get(key.replace("-", "").replace("_", "").lower())
    if short is None:
        raise UserError(f"unknown task {name!r}; valid tasks: {', '.join(specs)}")
    cls = _load(specs[short])
    if version is not None:
        own = re.search(r"-v(\d+)$", str(getattr(cls, "world", "")))
        if own is None or int(own.group(1)) != version:
            raise UserError(f"unknown version of task {short} in {name!r}: its version is "
                            f"{getattr(cls, 'world', short)!r} (or give {short!r})")
    return cls


def gym_id(task) -> str:
    """The gymnasium id of a task: ``cuco_bench/Walker-v0``."""
    return f"{NAMESPACE}/{resolve_task(task).world}"


def register_envs() -> None:
    """Register every task with gymnasium as ``cuco_bench/<Task>-v0`` (idempotent)."""
    import gymnasium

    for short, spec in task_specs().items():
        cls = _load(spec)
        env_id = f"{NAMESPACE}/{cls.world}"
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=spec, disable_env_checker=False)


@lru_cache(maxsize=None)
def algorithm_specs() -> dict:
    """Name -> "module:Class" for every known algorithm."""
    return _specs(IN_REPO_ALGORITHMS, "cuco_bench.algorithms")


def algorithm_names() -> list[str]:
    return list(algorithm_specs())


def with_settings(base: type, name: str, switches: dict, doc: str = "") -> type:
    """A subclass of the algorithm ``base`` registered as ``name`` whose presets (every scale) have the
    settings ``switches``: how a named variant is made (CuCo's ablations, the ``+corrected`` variants)."""
    import dataclasses
    from dataclasses import dataclass
    cfg_base = base.Config
    unknown = sorted(set(switches) - {f.name for f in dataclasses.fields(cfg_base)})
    if unknown:
        raise UserError(f"{name}: {cfg_base.__name__} has no setting {', '.join(unknown)}")

    @dataclass
    class Config(cfg_base):
        @classmethod
        def preset(cls, scale):
            return dataclasses.replace(cfg_base.preset(scale), **switches).validate()

    own = name[len(base.name):] if base.name and name.startswith(base.name) else name.partition("-")[2]
    cls_name = base.__name__ + "".join(w.capitalize() for w in re.split(r"[-_+]", own) if w)
    Config.__name__ = Config.__qualname__ = cls_name + "Config"
    cls = type(cls_name, (base,),
               {"Config": Config, "name": name, "__module__": base.__module__,
                "__doc__": doc or f"{name}: {base.__name__} with {switches}."})
    return cls


_VARIANT_CLASSES: dict = {}


def resolve_algorithm(name):
    """The algorithm class registered as ``name`` (hyphens and underscores are the same), or one of its
    named variants, ``<name>+<variant>`` (e.g. ``cuco+corrected``: see ``Algorithm.variants``)."""
    if isinstance(name, type):
        return name
    key, _, variant = str(name).strip().lower().partition("+")
    specs = algorithm_specs()
    norm = {k.replace("_", "-"): k for k in specs}
    if key.replace("_", "-") not in norm:
        raise UserError(f"unknown algorithm {name!r}; valid algorithms: {', '.join(specs)}")
    k = norm[key.replace("_", "-")]
    cls = _load(specs[k])
    cls.name = k
    if not variant:
        return cls
    variants = getattr(cls, "variants", {}) or {}
    if variant not in variants:
        valid = ", ".join(f"{k}+{v}" for v in variants) or "none"
        raise UserError(f"unknown variant {variant!r} of {k} in {name!r}; its variants: {valid}")
    full = f"{k}+{variant}"
    if (cls, full) not in _VARIANT_CLASSES:
        _VARIANT_CLASSES[cls, full] = with_settings(
            cls, full, variants[variant], f"{full}: {k} with {', '.join(f'{a}={b}' for a, b in variants[variant].items())}.")
    return _VARIANT_CLASSES[cls, full]


def describe_algorithm(cls, name: str = "") -> str:
    """One line describing an algorithm class: the first paragraph of its own docstring (else its
    module's), without a leading "<name>:" and without references to sections of design notes."""
    doc = (cls.__dict__.get("__doc__") or importlib.import_module(cls.__module__).__doc__ or "").strip()
    line = " ".join(doc.split("\n\n")[0].split())  # the first paragraph, on one line
    line = re.sub(r"\s*\((?:see\s+)?DESIGN\s*§\s*[\d.]+\)", "", line)
    line = re.sub(r"[,;]?\s*(?:see\s+)?DESIGN\s*§\s*[\d.]+", "", line)
    if name and line.lower().startswith(f"{name.lower()}:"):
        line = line[len(name) + 1:]
    return line.strip()
