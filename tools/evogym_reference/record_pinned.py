"""Record how EvoGym's simulator moves objects that mix fixed voxels with others, by running EvoGym itself.

Runs in the EvoGym virtual environment (README.md beside this file), never in the project's own: it
imports evogym only. Each case is a small world of objects built from arrays (no robot), stepped with
no actions; every object's point positions are written at every RECORD_EVERY-th step, in EvoGym's
environment units (the simulator's voxel units times VOXEL_SIZE 0.1), into one JSON file (by default
tests/data/evogym-pinned.json).

    python tools/evogym_reference/record_pinned.py [--out FILE]
"""

import argparse
import importlib.metadata
import json
from pathlib import Path

import numpy as np
from evogym import EvoSim, EvoWorld

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "tests" / "data" / "evogym-pinned.json"
STEPS, RECORD_EVERY = 100, 5
VOXEL_SIZE = 0.1


def cantilever(material, length):
    """One row: a fixed voxel at the left holding ``length`` voxels of ``material``."""
    return np.array([[5] + [material] * length])


def hanging(width, rows, gap):
    """A soft bar ``rows`` thick between two fixed pillars, ``gap`` empty rows above a fixed floor."""
    h = rows + gap + 1
    s = np.zeros((h, width + 2), dtype=int)
    s[h - 1, :] = 5
    s[:, 0] = 5
    s[:, -1] = 5
    s[:rows, 1:-1] = 2
    return s


def hook(length):
    """A fixed post and floor with a soft arm above the floor: the arm sags onto the floor of its own object."""
    s = np.zeros((3, length), dtype=int)
    s[0, 1:] = 2
    s[:, 0] = 5
    s[2, :] = 5
    return s


# name -> list of (object name, structure row 0 = top, x, y of its bottom-left cell)
CASES = {
    "rigid_cantilever": [("beam", cantilever(1, 7), 0, 20)],
    "soft_cantilever": [("beam", cantilever(2, 13), 0, 20)],
    "mixed_cantilever": [("beam", np.array([[5, 1, 2, 2, 2, 1, 2, 2, 2, 2]]), 0, 20)],
    "soft_bar_on_its_floor": [("bridge", hanging(23, 2, 2), 0, 0)],
    "soft_arm_on_its_floor": [("hook", hook(8), 0, 0)],
    "soft_arm_on_a_floor": [("arm", hook(8)[:1], 0, 2), ("floor", np.array([[5] + [0] * 7, [5] * 8]), 0, 0)],
}


def record(objects):
    world = EvoWorld()
    for name, structure, x, y in objects:
        world.add_from_array(name, structure, x, y)
    sim = EvoSim(world)
    sim.reset()
    points = {}
    for t in range(STEPS + 1):
        if t:
            sim.step()
        if t % RECORD_EVERY == 0:
            points[str(t)] = {
                name: (sim.object_pos_at_time(sim.get_time(), name) * VOXEL_SIZE).tolist() for name, *_ in objects
            }
    return {
        "objects": [
            {"name": name, "structure_row0_top": structure.tolist(), "x": x, "y": y}
            for name, structure, x, y in objects
        ],
        "points": points,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args()
    out = {
        "about": "EvoGym 2.0.0's simulator on objects that mix fixed voxels with others (no robot, no actions)",
        "environment": {"evogym": importlib.metadata.version("evogym"), "numpy": np.__version__},
        "conventions": {
            "points": "points[t][object] = [[x...], [y...]] in EvoGym's point order and environment units "
            "(voxel edge 0.1), t = steps taken, every " + str(RECORD_EVERY) + " steps",
            "objects": "structure row 0 = top; (x, y) its bottom-left cell; 1 rigid, 2 soft, 5 fixed",
        },
        "cases": {name: record(objects) for name, objects in CASES.items()},
    }
    args.out.write_text(json.dumps(out, separators=(",", ":")))
    print(f"wrote {args.out} ({args.out.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
