"""Copy the world (sim-file) JSON files of EvoGym 2.0's tasks out of the installed evogym package.

Runs in the EvoGym virtual environment (see README.md beside this file). It builds every registered task
once, notes which JSON files EvoGym's world loader reads for it (the task's world and any object files),
and copies those files byte for byte into the output folder (by default tests/data/evogym-worlds/),
together with evogym's licence and a SOURCE.md naming the version, the source folder and the files.

    python tools/evogym_reference/export_worlds.py [--out DIR]
"""

import argparse
import hashlib
import importlib.metadata
import json
import random
import shutil
from pathlib import Path

import evogym
import evogym.envs
import gymnasium as gym
import numpy as np
from record import DEFAULT_OUT, W5, json_loads_logged, simulator_version, task_ids

OUT = DEFAULT_OUT.parent / "evogym-worlds"


def licence_file():
    dist = importlib.metadata.distribution("evogym")
    for f in dist.files or []:
        if f.name.upper().startswith("LICEN"):
            return Path(dist.locate_file(f))
    raise SystemExit("evogym's distribution has no licence file")


def files_per_task():
    out = {}
    for env_id in task_ids():
        log = []
        random.seed(0)
        with json_loads_logged(log):
            env = gym.make(env_id, body=np.array(W5))
            env.reset(seed=0)
        env.close()
        out[env_id] = list(dict.fromkeys(log))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    data = Path(evogym.envs.BenchmarkBase.DATA_PATH)
    site = Path(evogym.__file__).resolve().parents[1]
    per_task = files_per_task()
    used = sorted({f for files in per_task.values() for f in files})
    unused = sorted(f.name for f in data.glob("*.json") if f.name not in used)
    args.out.mkdir(parents=True, exist_ok=True)
    for old in args.out.glob("*.json"):
        old.unlink()
    rows = []
    for name in used:
        shutil.copyfile(data / name, args.out / name)
        digest = hashlib.sha256((data / name).read_bytes()).hexdigest()
        state = json.loads((data / name).read_text())
        rows.append(
            f"| {name} | {state['grid_width']} x {state['grid_height']} | {', '.join(state['objects'])} | `{digest[:16]}` |"
        )
    licence = licence_file()
    shutil.copyfile(licence, args.out / "LICENSE")
    meta = importlib.metadata.metadata("evogym")
    version = importlib.metadata.version("evogym")
    lines = [
        "# EvoGym's world files",
        "",
        f"Byte-for-byte copies of JSON files shipped in the `evogym` package, version {version}",
        f"({simulator_version().replace('Using ', '')}), installed from PyPI, taken from its folder",
        f"`{data.relative_to(site)}/` (EvoGym's `BenchmarkBase.DATA_PATH`), written by",
        "`tools/evogym_reference/export_worlds.py`; see `tools/evogym_reference/README.md` for their format.",
        "",
        f"Licence: {meta['License'].splitlines()[0]} (the package's licence metadata; its classifier:",
        f"{', '.join(c for c in meta.get_all('Classifier') if c.startswith('License'))}). The full text, copied from",
        f"the package's `{licence.parent.name}/{licence.name}`, is `LICENSE` beside this file. These files are",
        "data from EvoGym, not part of cuco-bench's code.",
        "",
        "## Files",
        "",
        "| file | grid (width x height) | objects | sha256 (first 16) |",
        "| --- | --- | --- | --- |",
        *rows,
        "",
        f"JSON files in that folder that no task reads: {', '.join(unused) if unused else 'none'}.",
        "",
        "## The files each task reads",
        "",
        "In the order EvoGym's world loader reads them while the task is built and reset (the first is the",
        "task's world; the others are objects placed into it).",
        "",
        "| task | files |",
        "| --- | --- |",
        *(f"| {env_id} | {', '.join(files)} |" for env_id, files in per_task.items()),
        "",
    ]
    (args.out / "SOURCE.md").write_text("\n".join(lines))
    print(f"{len(used)} files into {args.out}")


if __name__ == "__main__":
    main()
