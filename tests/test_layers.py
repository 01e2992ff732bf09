"""The import direction of cuco_bench: each module imports only from its own layer or the ones below,
and never a plugin (``algorithms/``, ``tasks/``: the core finds those through the registry). Read from
the source with ``ast``, imports inside functions included."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "cuco_bench"

# bottom to top; a new module goes into the lowest layer whose modules it may import
LAYERS = [
    [
        "errors",
        "atomic",  # atomic writes and output-path checks
        "locks",  # the run directories' locks
        "store",  # run directories, checkpoints, file formats
        "results",  # run directories read into tables
        "outcome",  # how a job ended
        "provenance",
        "registry",
        "executors",
        "rl",
        "rl.device",
        "rl.gae",
        "rl.normalize",
        "rl.policy",
        "sim.constants",
        "sim.body",
        "sim.observe",
    ],
    ["sim", "sim.kernels", "sim.world", "sim.evogym_files", "sim.maps", "sim.batch", "sim.render"],  # the simulator
    ["scales", "bodies"],
    ["settings", "envs"],
    ["rl.ppo"],
    ["rl.controller"],
    ["algorithm"],  # the plugin interface
    ["population"],
    ["jobs", "reporters"],  # planning jobs; the reporters of a run
    ["runner", "tensorboard"],  # running one job; its TensorBoard reporter
    ["batch"],  # many jobs at once, over an executor, with progress bars
    # the campaign's run queue (runs cuco-bench run in child processes)
    ["queue", "queue.entries", "queue.runs", "queue.estimates", "queue.cpu", "queue.status", "queue.scheduler"],
    ["rollout", "bench", "testing"],  # replays, benchmarks, the plugins' conformance kit
    ["cli", "__main__", ""],  # the command line ("": the package itself)
]
LAYER = {("cuco_bench." + m).rstrip("."): i for i, layer in enumerate(LAYERS) for m in layer}


def module_name(path: Path) -> str:
    parts = ("cuco_bench",) + path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path) -> set[str]:
    """The modules ``path`` imports (absolute names), wherever the import statement stands."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            if node.module:  # "from . import x" imports the submodule x, not the package's other modules
                out.add(module)
            out.update(f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in LAYER)
    return out


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer():
    missing = [module_name(p) for p in MODULES if module_name(p) not in LAYER]
    assert not missing, f"add {missing} to tests/test_layers.py LAYERS"


@pytest.mark.parametrize("path", MODULES, ids=module_name)
def test_imports_go_down_and_never_into_a_plugin(path):
    me = module_name(path)
    for other in sorted(imported(path)):
        top = other.split(".")[0]
        plugin = other.split(".")[:2] in (["cuco_bench", "algorithms"], ["cuco_bench", "tasks"]) or top in (
            "algorithms",
            "tasks",
        )
        assert not plugin, f"{me} imports the plugin {other}: use the registry"
        assert other.split(".")[:2] != ["cuco_bench", "reports"], f"{me} imports the reports ({other})"
        if top == "cuco_bench" and other in LAYER and me in LAYER:
            assert LAYER[other] <= LAYER[me], (
                f"{me} (layer {LAYER[me]}) imports {other} (layer {LAYER[other]}), a higher layer"
            )
