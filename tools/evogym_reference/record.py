"""Record reference episodes of every task registered by EvoGym 2.0, by running EvoGym itself.

Runs in a separate EvoGym virtual environment (see README.md beside this file), never in the project's
own: it imports evogym and gymnasium only. For each task it runs full episodes (until terminated or
truncated) of two bodies under open-loop sine controllers and writes one compact JSON file per task,
plus an index, into the output folder (by default tests/data/evogym-tasks/).

    python tools/evogym_reference/record.py [--out DIR] [--tasks Walker-v0 ...]
"""

import argparse
import contextlib
import importlib.metadata
import io
import json
import os
import platform
import random
import re
import subprocess
import sys
import warnings
from pathlib import Path

import evogym
import evogym.envs
import evogym.world
import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "tests" / "data" / "evogym-tasks"

# The controller: a_i(k) = clip(OFFSET + AMP * sin(2*pi*k/PERIOD + phi_i), LOW, HIGH) at the k-th step() call.
OFFSET, AMP, PERIOD, LOW, HIGH = 1.1, 0.5, 20.0, 0.6, 1.6

# A hand-made walker-like 5x5 body (row 0 = top): a rigid top row, horizontal actuators with a soft
# middle column, vertical-actuator legs around an empty middle column.
W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]
W5_PHASE_SEED = 27
SAMPLE_SEED_BASE = 100  # the sampled body of the task at position i of EvoGym's task list: seed 100 + i
RESET_SEED = 0
DESIGN_SHAPE = (5, 5)

# Observations: every step's first OBS_HEAD components, and full vectors at t < OBS_FULL_FIRST,
# at every multiple of OBS_FULL_EVERY and at the last t. With --obs full: every full vector.
OBS_HEAD, OBS_FULL_FIRST, OBS_FULL_EVERY = 10, 10, 25
ROBOT_POINTS_EVERY = 50

UNSTABLE_MESSAGE = "SIMULATION UNSTABLE"
ANSI = r"\x1b\[[0-9;]*m"  # the colour codes of gymnasium's warnings


def sine_action(k, phases):
    return np.clip(OFFSET + AMP * np.sin(2 * np.pi * k / PERIOD + phases), LOW, HIGH)


def phases_for(seed, n):
    return np.random.default_rng(seed).uniform(0.0, 2 * np.pi, n)


def task_ids():
    """EvoGym's registered tasks, in the order of evogym.BASELINE_ENV_NAMES."""
    registered = [k for k, spec in gym.registry.items() if str(spec.entry_point).startswith("evogym.envs")]
    baseline = list(evogym.BASELINE_ENV_NAMES)
    if sorted(registered) != sorted(baseline):
        raise SystemExit(f"registry and BASELINE_ENV_NAMES differ: {sorted(set(registered) ^ set(baseline))}")
    return baseline


def sampled_body(seed):
    random.seed(seed)
    body, _ = evogym.sample_robot(DESIGN_SHAPE)
    return body.astype(int).tolist()


def simulator_version():
    code = "from evogym.simulator_cpp import Sim; Sim.get_version()"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return out.strip()


def environment_info():
    return {
        "evogym": importlib.metadata.version("evogym"),
        "evogym_simulator": simulator_version(),
        "gymnasium": importlib.metadata.version("gymnasium"),
        "numpy": np.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "system": platform.system(),
    }


def constants():
    """The simulator-related values that EvoGym exposes to Python (its C++ constants are not exposed)."""
    return {
        "VOXEL_TYPES": dict(evogym.VOXEL_TYPES),
        "EvoSim.VOXEL_SIZE": evogym.EvoSim.VOXEL_SIZE,
        "BenchmarkBase.VOXEL_SIZE": evogym.envs.BenchmarkBase.VOXEL_SIZE,
        "BenchmarkBase.DATA_PATH": "evogym/envs/sim_files (inside the installed package)",
    }


@contextlib.contextmanager
def json_loads_logged(log):
    """Note the basename of every JSON file EvoGym's world loader reads while the block runs."""
    original = evogym.world.EvoWorld.add_from_json

    def logged(self, file_path):
        log.append(os.path.basename(file_path))
        return original(self, file_path)

    evogym.world.EvoWorld.add_from_json = logged
    try:
        yield log
    finally:
        evogym.world.EvoWorld.add_from_json = original


def json_object_names(file_name):
    with open(os.path.join(evogym.envs.BenchmarkBase.DATA_PATH, file_name)) as f:
        return list(json.load(f)["objects"])


def describe_world(world, env):
    objects = []
    for name, obj in world.objects.items():
        structure = obj.get_structure().astype(int)
        counts = {str(t): int((structure == t).sum()) for t in range(1, 6) if (structure == t).any()}
        objects.append(
            {
                "name": name,
                "is_robot": bool(((structure == 3) | (structure == 4)).any()),
                "pos_bottom_left_voxel": [int(obj.pos.x), int(obj.pos.y)],
                "structure_row0_top": structure.tolist(),
                "voxel_type_counts": counts,
                "n_points": int(env.object_pos_at_time(env.get_time(), name).shape[1]),
            }
        )
    return {"grid_width": int(world.grid_size.x), "grid_height": int(world.grid_size.y), "objects": objects}


def task_extras(env):
    """Values a task draws from Python's random module at reset, read back from the environment."""
    extras = {}
    if hasattr(env, "offsetx"):
        extras["package_offset_xy_voxels"] = [int(env.offsetx), int(env.offsety)]
    if hasattr(env, "goals"):
        extras["goals_x_voxels"] = [int(g.x_goal) for g in env.goals]
    return extras


def com(env, name):
    return np.mean(env.object_pos_at_time(env.get_time(), name), axis=1)


def run_episode(env_id, body, phases, obs_mode):
    loads_make, loads_reset = [], []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        random.seed(RESET_SEED)
        with json_loads_logged(loads_make):
            wrapped = gym.make(env_id, body=np.array(body))
        env = wrapped.unwrapped
        random.seed(RESET_SEED)
        with json_loads_logged(loads_reset):
            obs, _ = wrapped.reset(seed=RESET_SEED)
        names = [n for n in env.world.objects if n != "robot"]
        world = describe_world(env.world, env)
        initial_points = {n: env.object_pos_at_time(env.get_time(), n).tolist() for n in ["robot", *names]}
        n_act = int(env.get_actuator_indices("robot").size)
        if len(phases) != n_act:
            raise ValueError(f"{env_id}: {len(phases)} phases for {n_act} actuators")
        robot_com = [com(env, "robot").tolist()]
        robot_ort = [float(env.object_orientation_at_time(env.get_time(), "robot"))]
        object_com = {n: [com(env, n).tolist()] for n in names}
        observations = [np.asarray(obs, dtype=float).tolist()]
        robot_points = {"0": initial_points["robot"]}
        rewards, terminated, truncated, unstable = [], [], [], []
        limit = wrapped.spec.max_episode_steps
        for k in range(limit + 1):
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                obs, reward, term, trunc, _ = wrapped.step(sine_action(k, phases))
            if UNSTABLE_MESSAGE in out.getvalue():
                unstable.append(k)
            rewards.append(float(reward))
            terminated.append(bool(term))
            truncated.append(bool(trunc))
            robot_com.append(com(env, "robot").tolist())
            robot_ort.append(float(env.object_orientation_at_time(env.get_time(), "robot")))
            for n in names:
                object_com[n].append(com(env, n).tolist())
            observations.append(np.asarray(obs, dtype=float).tolist())
            if (k + 1) % ROBOT_POINTS_EVERY == 0 or term or trunc:
                robot_points[str(k + 1)] = env.object_pos_at_time(env.get_time(), "robot").tolist()
            if term or trunc:
                break
        extras = task_extras(env)
        info = {
            "obs_shape": list(wrapped.observation_space.shape),
            "action_shape": list(wrapped.action_space.shape),
            "action_low_high": [float(wrapped.action_space.low.min()), float(wrapped.action_space.high.max())],
            "obs_low_high": [float(wrapped.observation_space.low.min()), float(wrapped.observation_space.high.max())],
            "actuator_indices": env.get_actuator_indices("robot").astype(int).tolist(),
            "entry_point": str(wrapped.spec.entry_point),
            "max_episode_steps": int(limit),
        }
        wrapped.close()
    steps = len(rewards)
    objects = {}
    for n, traj in object_com.items():
        arr = np.array(traj)
        if np.all(arr == arr[0]):
            objects[n] = {"static": True, "com": arr[0].tolist()}
        else:
            objects[n] = {"static": False, "com": traj}
    if obs_mode == "full":
        obs_record = {"mode": "full", "obs": observations}
    else:
        keep = sorted({t for t in range(steps + 1) if t < OBS_FULL_FIRST or t % OBS_FULL_EVERY == 0} | {steps})
        obs_record = {
            "mode": "head",
            "head_components": OBS_HEAD,
            "head": [o[:OBS_HEAD] for o in observations],
            "full": {str(t): observations[t] for t in keep},
        }
    messages = sorted({f"{w.category.__name__}: {re.sub(ANSI, '', str(w.message))}" for w in caught})
    episode = {
        "steps": steps,
        "total_reward": float(sum(rewards)),
        "terminated": terminated[-1],
        "truncated": truncated[-1],
        "unstable_steps": unstable,
        "final_robot_com": robot_com[-1],
        "reward": rewards,
        "terminated_per_step": terminated,
        "truncated_per_step": truncated,
        "robot_com": robot_com,
        "robot_orientation": robot_ort,
        "objects_com": objects,
        "observations": obs_record,
        "robot_points": robot_points,
        "initial_points": initial_points,
        "task_random_draws": extras,
        "warnings": messages,
    }
    return episode, info, world, loads_make, loads_reset


def record_task(index, env_id, obs_mode):
    seed = SAMPLE_SEED_BASE + index
    bodies = [
        {"name": "W5", "source": "hand-made walker-like 5x5 body", "matrix": W5, "phase_seed": W5_PHASE_SEED},
        {
            "name": f"S{seed}",
            "source": f"random.seed({seed}); evogym.sample_robot({DESIGN_SHAPE})[0] as int",
            "matrix": sampled_body(seed),
            "phase_seed": seed,
        },
    ]
    record = {"env_id": env_id, "bodies": [], "episodes": []}
    for b in bodies:
        m = np.array(b["matrix"])
        n_act = int(((m == 3) | (m == 4)).sum())
        phases = phases_for(b["phase_seed"], n_act)
        b = dict(b, shape=list(m.shape), is_connected=bool(evogym.is_connected(m)))
        b["has_actuator"] = bool(evogym.has_actuator(m))
        b["n_actuators"] = n_act
        episode, info, world, loads_make, loads_reset = run_episode(env_id, b["matrix"], phases, obs_mode)
        b.update(
            actuator_indices=info["actuator_indices"], obs_shape=info["obs_shape"], action_shape=info["action_shape"]
        )
        record["bodies"].append(b)
        controller = {
            "type": "sine",
            "phase_seed": b["phase_seed"],
            "phases": phases.tolist(),
            "offset": OFFSET,
            "amp": AMP,
            "period": PERIOD,
            "clip": [LOW, HIGH],
        }
        record["episodes"].append({"body": b["name"], "controller": controller, "world_built": world, **episode})
        record.setdefault("entry_point", info["entry_point"])
        record.setdefault("max_episode_steps", info["max_episode_steps"])
        record.setdefault("action_low_high", info["action_low_high"])
        record.setdefault("obs_low_high", info["obs_low_high"])
        record.setdefault("json_files_loaded_by_constructor", loads_make)
        record.setdefault("json_files_loaded_by_reset", loads_reset)
    files = list(dict.fromkeys(record["json_files_loaded_by_constructor"] + record["json_files_loaded_by_reset"]))
    record["world_file"] = files[0]
    record["json_files"] = {f: {"object_names": json_object_names(f)} for f in files}
    return record


def conventions():
    return {
        "units": "positions in EvoGym's environment units (BenchmarkBase scales the simulator by VOXEL_SIZE 0.1: a voxel edge is 0.1); com = plain mean of an object's point masses",
        "body": "body[row][col], row 0 = TOP row; 0 empty, 1 rigid, 2 soft, 3 horizontal actuator, 4 vertical actuator (5 fixed: terrain only); actuator i = the i-th actuator voxel in row-major order of the body (EvoGym's get_actuator_indices, listed per body)",
        "controller": f"at the k-th step() call (k = 0 right after reset): a_i(k) = clip({OFFSET} + {AMP}*sin(2*pi*k/{PERIOD} + phi_i), {LOW}, {HIGH}); phi = numpy.random.default_rng(phase_seed).uniform(0, 2*pi, n_actuators), listed per episode",
        "bodies": f"per task two bodies: W5 (fixed, phase_seed {W5_PHASE_SEED}) and S<seed> = evogym.sample_robot({DESIGN_SHAPE}) right after random.seed(seed), seed = {SAMPLE_SEED_BASE} + the task's position in evogym.BASELINE_ENV_NAMES, phase_seed = seed",
        "randomness": f"Python's random module is seeded with {RESET_SEED} right before gym.make and again right before reset (EvoGym's envs ignore reset(seed=...); Catcher-v0 draws its package offset and BidirectionalWalker-v0 its goals from random at reset: see task_random_draws)",
        "time_index": "t = 0 is the state after reset; t = k + 1 the state after the k-th step() call. reward[k], terminated_per_step[k], truncated_per_step[k] are step k's returns; robot_com, objects_com and observations are indexed by t (steps + 1 entries)",
        "robot_orientation": "EvoGym's object_orientation_at_time(t, \"robot\"): radians, counter-clockwise from the x axis, in [0, 2*pi] (its docstring), indexed by t",
        "objects_com": "every world object but the robot, named as in the built world (EvoWorld.objects); static objects (com identical at every t) keep one com",
        "observations": f"mode 'head': every t's first {OBS_HEAD} components ('head') and full vectors ('full', keyed by t) at t < {OBS_FULL_FIRST}, every multiple of {OBS_FULL_EVERY} and the last t; mode 'full': every t's full vector",
        "points": f"initial_points: every object's point positions at t = 0 as EvoGym returns them, [[x...], [y...]] in the simulator's point order; robot_points: the robot's at t = 0, every {ROBOT_POINTS_EVERY} steps and the last t",
        "world_built": "the EvoWorld the environment built: grid size, and per object its bottom-left voxel (x, y; y up), its structure (row 0 = top) and point count",
        "floats": "float64 values as Python floats (JSON repr round-trips exactly)",
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.add_argument("--tasks", nargs="*", help="a subset of the task ids (default: all 32)")
    p.add_argument("--obs", choices=["head", "full"], default="head", help="observations stored (see conventions)")
    args = p.parse_args(argv)
    ids = task_ids()
    chosen = args.tasks or ids
    unknown = sorted(set(chosen) - set(ids))
    if unknown:
        raise SystemExit(f"not EvoGym tasks: {unknown}")
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"environment": environment_info(), "constants": constants(), "conventions": conventions()}
    index_path = args.out / "index.json"
    index = json.loads(index_path.read_text())["tasks"] if index_path.exists() and args.tasks else {}
    for env_id in chosen:
        record = record_task(ids.index(env_id), env_id, args.obs)
        record = {"about": f"EvoGym {meta['environment']['evogym']} reference episodes of {env_id}", **meta, **record}
        path = args.out / f"{env_id}.json"
        path.write_text(json.dumps(record, separators=(",", ":")))
        index[env_id] = {
            "world_file": record["world_file"],
            "json_files": list(record["json_files"]),
            "max_episode_steps": record["max_episode_steps"],
            "bodies": {b["name"]: b["matrix"] for b in record["bodies"]},
            "obs_shape": {b["name"]: b["obs_shape"] for b in record["bodies"]},
            "action_shape": {b["name"]: b["action_shape"] for b in record["bodies"]},
            "episodes": [
                {
                    "body": e["body"],
                    "steps": e["steps"],
                    "total_reward": e["total_reward"],
                    "terminated": e["terminated"],
                    "truncated": e["truncated"],
                    "unstable_steps": e["unstable_steps"],
                }
                for e in record["episodes"]
            ],
            "file_bytes": path.stat().st_size,
        }
        summary = ", ".join(
            f"{e['body']}: {e['steps']} steps, reward {e['total_reward']:.6f}" for e in record["episodes"]
        )
        print(f"{env_id}: {summary}", flush=True)
    ordered = {k: index[k] for k in ids if k in index}
    index_path.write_text(json.dumps({**meta, "task_order": ids, "tasks": ordered}, indent=1))


if __name__ == "__main__":
    main()
