"""The registry of tasks and algorithms: the in-repo ones plus third-party entry points.

One rule for both kinds. A task's or an algorithm's **name** is the name it is registered under (its
line below, or its entry point's name: ``low-hurdles = "pkg.hurdles:LowHurdler"`` is ``low-hurdles``),
lower-cased, and nothing else: the job, its ``config.json`` and its run directory
(``results/<scale>/<task>/<algo>/seed-N``) carry that name, and nothing re-derives it from a class
name. A lookup ignores case and treats ``-`` and ``_`` as absent, so ``Low_Hurdles``, ``lowhurdles``
and ``low-hurdles`` are one name (and ``PlatformJumper`` finds ``platform_jumper``). A task also
answers to its world (``Walker-v0``, with its own version only) and gymnasium id
(``cuco_bench/Walker-v0``) and to its class name; an algorithm to ``<name>+<variant>``
(``cuco+corrected``: see ``Algorithm.variants``).

Third-party tasks are :class:`cuco_bench.envs.VoxelTaskEnv` classes declared under the entry-point
group ``cuco_bench.tasks``, algorithms :class:`cuco_bench.algorithm.Algorithm` classes under
``cuco_bench.algorithms`` (docs/plugins.md). A third-party entry point whose name collides with a known
one, or is not a plain name (letters, digits, ``-``, ``_``), or that cannot be imported, is skipped
with one warning line on stderr naming it; the listings and every other plugin go on, and asking for
it by name is a one-line error. The registry returns the classes as their modules define them: it sets
no attribute on them.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
import sys
from dataclasses import dataclass
from functools import cache
from importlib.metadata import entry_points

from .errors import UserError

IN_REPO_TASKS = {
    "walker": "cuco_bench.tasks.walker:Walker",
    "pusher": "cuco_bench.tasks.pusher:Pusher",
    "up_stepper": "cuco_bench.tasks.up_stepper:UpStepper",
    "jumper": "cuco_bench.tasks.jumper:Jumper",
    "platform_jumper": "cuco_bench.tasks.platform_jumper:PlatformJumper",
    "thrower": "cuco_bench.tasks.thrower:Thrower",
    "climber": "cuco_bench.tasks.climber:Climber",
    "lifter": "cuco_bench.tasks.lifter:Lifter",
    # EvoGym's other tasks (its 2.0 registry), read from its own world files
    "pusher_v1": "cuco_bench.tasks.pusher_v1:PusherV1",
    "climber_v1": "cuco_bench.tasks.climber_v1:ClimberV1",
    "climber_v2": "cuco_bench.tasks.climber_v2:ClimberV2",
    "down_stepper": "cuco_bench.tasks.down_stepper:DownStepper",
    "obstacle_traverser": "cuco_bench.tasks.obstacle_traverser:ObstacleTraverser",
    "obstacle_traverser_v1": "cuco_bench.tasks.obstacle_traverser_v1:ObstacleTraverserV1",
    "hurdler": "cuco_bench.tasks.hurdler:Hurdler",
    "gap_jumper": "cuco_bench.tasks.gap_jumper:GapJumper",
    "bridge_walker": "cuco_bench.tasks.bridge_walker:BridgeWalker",
    "cave_crawler": "cuco_bench.tasks.cave_crawler:CaveCrawler",
    "carrier": "cuco_bench.tasks.carrier:Carrier",
    "carrier_v1": "cuco_bench.tasks.carrier_v1:CarrierV1",
    "beam_toppler": "cuco_bench.tasks.beam_toppler:BeamToppler",
    "beam_slider": "cuco_bench.tasks.beam_slider:BeamSlider",
    "catcher": "cuco_bench.tasks.catcher:Catcher",
    "flipper": "cuco_bench.tasks.flipper:Flipper",
    "balancer": "cuco_bench.tasks.balancer:Balancer",
    "balancer_v1": "cuco_bench.tasks.balancer_v1:BalancerV1",
    "traverser": "cuco_bench.tasks.traverser:Traverser",
    "bidirectional_walker": "cuco_bench.tasks.bidirectional_walker:BidirectionalWalker",
    "area_maximizer": "cuco_bench.tasks.area_maximizer:AreaMaximizer",
    "area_minimizer": "cuco_bench.tasks.area_minimizer:AreaMinimizer",
    "wingspan_mazimizer": "cuco_bench.tasks.wingspan_mazimizer:WingspanMazimizer",
    "height_maximizer": "cuco_bench.tasks.height_maximizer:HeightMaximizer",
}
NAMESPACE = "cuco_bench"
TASK_GROUP, ALGORITHM_GROUP = "cuco_bench.tasks", "cuco_bench.algorithms"

# algorithm name -> "module:Class"; third parties add theirs under the entry point group
# ``cuco_bench.algorithms`` (name = "package.module:Class")
IN_REPO_ALGORITHMS = {
    "random-search": "cuco_bench.algorithms.random_search:RandomSearch",
    "ga": "cuco_bench.algorithms.ga:GA",
    "cppn_neat": "cuco_bench.algorithms.cppn_neat:CPPNNEAT",
    "bo": "cuco_bench.algorithms.bo:BO",
    "cuco": "cuco_bench.algorithms.cuco:CuCo",
    "cuco-ncu": "cuco_bench.algorithms.cuco:CuCoNCU",
    "cuco-nat": "cuco_bench.algorithms.cuco:CuCoNAT",
    "cuco-nim": "cuco_bench.algorithms.cuco:CuCoNIM",
    "cuco-nid": "cuco_bench.algorithms.cuco:CuCoNID",
    "cuco-nic": "cuco_bench.algorithms.cuco:CuCoNIC",
    "cuco-nidc": "cuco_bench.algorithms.cuco:CuCoNIDC",
    "cuco-cppn": "cuco_bench.algorithms.cuco:CuCoCPPN",
}

NAME_RE = re.compile(r"[a-z0-9][a-z0-9_-]*")
WARNED: set = set()


def warn(message: str) -> None:
    """One line on stderr, once per message for the process."""
    if message not in WARNED:
        WARNED.add(message)
        print(f"cuco-bench: warning: {message}", file=sys.stderr, flush=True)


def lookup_key(name: str) -> str:
    """What two spellings of one name share: lower case, without ``-`` and ``_``."""
    return re.sub(r"[-_]", "", str(name).strip().lower())


def _specs(kind: str, in_repo: dict, group: str) -> dict:
    """Name -> "module:Class": the in-repo entries first, then the entry points of ``group`` (a name that
    is not plain, or that another entry already has, is skipped with a warning)."""
    specs = dict(in_repo)
    keys = {lookup_key(k): k for k in specs}
    for ep in entry_points(group=group):
        name = ep.name.strip().lower()
        where = f"{kind} entry point {ep.name!r} = {ep.value!r} ({group})"
        if not NAME_RE.fullmatch(name):
            warn(f"{where} skipped: a name is letters, digits, '-' and '_'")
        elif lookup_key(name) in keys:
            if specs[keys[lookup_key(name)]] != ep.value:  # the same package seen twice on the path: no news
                warn(
                    f"{where} skipped: the name is taken by {keys[lookup_key(name)]!r} "
                    f"= {specs[keys[lookup_key(name)]]!r}"
                )
        else:
            specs[name] = ep.value
            keys[lookup_key(name)] = name
    return specs


@cache
def task_specs() -> dict:
    """Name -> "module:Class" for every registered task (including ones whose import fails)."""
    return _specs("task", IN_REPO_TASKS, TASK_GROUP)


@cache
def algorithm_specs() -> dict:
    """Name -> "module:Class" for every registered algorithm (including ones whose import fails)."""
    return _specs("algorithm", IN_REPO_ALGORITHMS, ALGORITHM_GROUP)


class Unloadable(UserError):
    """A third-party entry point whose module or class cannot be imported."""


def _import(spec: str):
    module, _, attr = spec.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _load(spec: str, name: str = "", kind: str = "", in_repo: bool = True):
    """The object ``module:attr`` names. A third-party one that fails to import is an :class:`Unloadable`
    naming it and the cause; an in-repo one's failure is a bug and keeps its traceback."""
    if in_repo:
        return _import(spec)
    try:
        return _import(spec)
    except Exception as exc:  # any failure of someone else's import: it must not take the others down
        cause = f"{exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''}".rstrip(": ")
        raise Unloadable(
            f"{kind} {name!r} ({spec}) cannot be imported: {cause} "
            f"(python -c 'import {spec.partition(':')[0]}' shows the traceback)"
        ) from None


class Registry:
    """One kind of plugin (tasks or algorithms): its names, and their classes."""

    def __init__(self, kind: str, specs, in_repo: dict):
        self.kind, self._specs, self.in_repo = kind, specs, in_repo

    def specs(self) -> dict:
        return self._specs()

    def load(self, name: str):
        """The class registered as ``name`` (a registered name exactly)."""
        spec = self.specs()[name]
        return _load(spec, name, self.kind, in_repo=self.in_repo.get(name) == spec)

    def loadable(self) -> dict:
        """Name -> class for every name whose class imports; the others skipped with a warning each."""
        out = {}
        for name in self.specs():
            try:
                out[name] = self.load(name)
            except Unloadable as exc:
                warn(f"{exc}; skipped")
        return out

    def canonical(self, name: str, aliases=None) -> str | None:
        """The registered name a spelling stands for, or None. ``aliases(name, cls) -> [spellings]``:
        other names a class answers to, tried (loading the classes) only when no name matches."""
        key = lookup_key(name)
        specs = self.specs()
        for k in specs:
            if lookup_key(k) == key:
                return k
        if aliases is not None:
            for k in specs:
                try:
                    cls = self.load(k)
                except Unloadable:
                    continue
                if any(lookup_key(a) == key for a in aliases(k, cls)):
                    return k
        return None

    def unknown(self, name) -> UserError:
        return UserError(f"unknown {self.kind} {name!r}; valid {self.kind}s: {', '.join(self.specs())}")


# (the spec functions looked up at each call, so a test or a host program may replace them)
TASKS = Registry("task", lambda: task_specs(), IN_REPO_TASKS)
ALGORITHMS = Registry("algorithm", lambda: algorithm_specs(), IN_REPO_ALGORITHMS)


# ---- tasks -------------------------------------------------------------------------------------------
def task_names() -> list[str]:
    """The names of the tasks that can be loaded (a broken entry point skipped with a warning)."""
    return list(TASKS.loadable())


SUITE_PREFIX = "suite:"


def suites() -> dict[str, list[str]]:
    """Suite name -> the registered names of its tasks, in registry order (each task's ``suites``)."""
    members: dict[str, list[str]] = {}
    for name, cls in TASKS.loadable().items():
        for suite in getattr(cls, "suites", ()):
            members.setdefault(str(suite), []).append(name)
    return members


def expand_tasks(names) -> list[str]:
    """Task names with each ``suite:NAME`` replaced by its tasks' names; ``UserError`` naming the valid
    suites for an unknown one."""
    out: list[str] = []
    for name in names:
        text = str(name).strip()
        if not text.lower().startswith(SUITE_PREFIX):
            out.append(text)
            continue
        suite, known = text[len(SUITE_PREFIX) :].strip().lower(), suites()
        if suite not in known:
            raise UserError(
                f"unknown suite {text!r}; valid suites: {', '.join(SUITE_PREFIX + k for k in known) or 'none'}"
            )
        out.extend(known[suite])
    return out


def _split_task(name) -> tuple[str, int | None]:
    key = str(name).strip()
    if key.lower().startswith(NAMESPACE + "/"):
        key = key[len(NAMESPACE) + 1 :]
    m = re.search(r"-[vV](\d+)$", key)
    if m:
        return key[: m.start()], int(m.group(1))
    return key, None


def _world_stem(cls) -> str:
    return re.sub(r"-v\d+$", "", str(getattr(cls, "world", "")))


def task_name(name) -> str:
    """The registered name of a task given by any of its names (see the module docstring), or of a task
    class; ``UserError`` naming the valid ones otherwise."""
    if isinstance(name, type):
        for k in task_specs():
            try:
                if TASKS.load(k) is name:
                    return k
            except Unloadable:
                continue
        raise UserError(
            f"task class {name.__module__}.{name.__qualname__} is not registered (docs/plugins.md, 'Adding a task')"
        )
    if str(name).strip().lower().startswith(SUITE_PREFIX):
        raise UserError(f"{str(name).strip()!r} is a suite of tasks; give one task here (see 'cuco-bench tasks')")
    key, version = _split_task(name)
    if version is not None:  # a world with its version names one task: Pusher-v1 is not Pusher-v0
        world = lookup_key(f"{key}-v{version}")
        for k in task_specs():
            try:
                if lookup_key(getattr(TASKS.load(k), "world", "")) == world:
                    return k
            except Unloadable:
                continue
    short = TASKS.canonical(key, aliases=lambda k, cls: (_world_stem(cls), cls.__name__))
    if short is None:
        raise TASKS.unknown(name)
    if version is not None:
        cls = TASKS.load(short)
        own = re.search(r"-v(\d+)$", str(getattr(cls, "world", "")))
        if own is None or int(own.group(1)) != version:
            raise UserError(
                f"unknown version of task {short} in {name!r}: its version is "
                f"{getattr(cls, 'world', short)!r} (or give {short!r})"
            )
    return short


def resolve_task(name):
    """The task class for any of its names, case-insensitively, with or without its version (its
    own: ``walker-v0``, not ``walker-v9``); ``UserError`` naming the valid ones otherwise."""
    if isinstance(name, type):
        return name
    return TASKS.load(task_name(name))


def gym_id(task) -> str:
    """The gymnasium id of a task: ``cuco_bench/Walker-v0``."""
    return f"{NAMESPACE}/{resolve_task(task).world}"


def register_envs() -> None:
    """Register every task with gymnasium as ``cuco_bench/<World>`` (idempotent; a broken entry point
    is skipped with a warning)."""
    import gymnasium  # (the simulator alone works without gymnasium: see cuco_bench/__init__.py)

    for short, cls in TASKS.loadable().items():
        env_id = f"{NAMESPACE}/{cls.world}"
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=task_specs()[short], disable_env_checker=False)


# ---- algorithms --------------------------------------------------------------------------------------
def algorithm_names() -> list[str]:
    """The names of the algorithms that can be loaded (a broken entry point skipped with a warning)."""
    return list(ALGORITHMS.loadable())


def algorithm_name(name) -> str:
    """The registered name of an algorithm, ``<name>+<variant>`` for a named variant (the variant
    lower-cased); ``UserError`` naming the valid ones otherwise."""
    key, plus, variant = str(name).strip().partition("+")
    base = ALGORITHMS.canonical(key)
    if base is None:
        raise ALGORITHMS.unknown(name)
    if not plus:
        return base
    cls = ALGORITHMS.load(base)
    variant = variant.strip().lower()
    variants = getattr(cls, "variants", {}) or {}
    if variant not in variants:
        valid = ", ".join(f"{base}+{v}" for v in variants) or "none"
        raise UserError(f"unknown variant {variant!r} of {base} in {name!r}; its variants: {valid}")
    return f"{base}+{variant}"


def with_settings(base: type, name: str, switches: dict, doc: str = "") -> type:
    """A subclass of the algorithm ``base`` registered as ``name`` (its ``name`` attribute) whose presets
    (every scale) have the settings ``switches``: how a named variant is made (CuCo's ablations, the
    ``+corrected`` variants)."""
    cfg_base = base.Config
    unknown = sorted(set(switches) - {f.name for f in dataclasses.fields(cfg_base)})
    if unknown:
        raise UserError(f"{name}: {cfg_base.__name__} has no setting {', '.join(unknown)}")

    @dataclass
    class Config(cfg_base):
        @classmethod
        def preset(cls, scale):
            return dataclasses.replace(cfg_base.preset(scale), **switches).validate()

    own = name.partition("+")[2] if "+" in name else name.partition("-")[2]
    cls_name = base.__name__ + "".join(w.capitalize() for w in re.split(r"[-_+]", own) if w)
    Config.__name__ = Config.__qualname__ = cls_name + "Config"
    cls = type(
        cls_name,
        (base,),
        {
            "Config": Config,
            "name": name,
            "__module__": base.__module__,
            "__doc__": doc or f"{name}: {base.__name__} with {switches}.",
        },
    )
    return cls


_VARIANT_CLASSES: dict = {}


def resolve_algorithm(name):
    """The algorithm class registered as ``name`` (see :func:`algorithm_name` for the spellings), or one
    of its named variants, ``<name>+<variant>`` (e.g. ``cuco+corrected``: see ``Algorithm.variants``),
    a subclass made once per process by :func:`with_settings`."""
    if isinstance(name, type):
        return name
    full = algorithm_name(name)
    base, _, variant = full.partition("+")
    cls = ALGORITHMS.load(base)
    if not variant:
        return cls
    if (cls, full) not in _VARIANT_CLASSES:
        switches = cls.variants[variant]
        _VARIANT_CLASSES[cls, full] = with_settings(
            cls, full, switches, f"{full}: {base} with {', '.join(f'{a}={b}' for a, b in switches.items())}."
        )
    return _VARIANT_CLASSES[cls, full]


def describe_algorithm(cls, name: str = "") -> str:
    """One line describing an algorithm class: the first paragraph of its own docstring (else its
    module's), without a leading "<name>:"."""
    doc = (cls.__dict__.get("__doc__") or importlib.import_module(cls.__module__).__doc__ or "").strip()
    line = " ".join(doc.split("\n\n")[0].split())  # the first paragraph, on one line
    if name and line.lower().startswith(f"{name.lower()}:"):
        line = line[len(name) + 1 :]
    return line.strip()
