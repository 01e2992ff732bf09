"""EvoGym's own speed on the cases of ``cuco-bench bench sim``, by running EvoGym 2.0 itself.

Runs in the EvoGym virtual environment (README.md beside this file), never in the project's. Each case
is a task's world with the body W5 under the sine controller ``cuco-bench bench sim`` uses, restarted
every 500 steps or at an unstable step, one environment step per call, for ``--seconds`` after 20
untimed steps. Two figures per case: ``sim``, EvoGym's physics step alone (``EvoGymBase.step``, the
action clipping and the C++ simulator: what ``bench sim`` times of ours), and ``env``, the task's
``step`` (physics, observation and reward, through gymnasium's wrappers). One JSON line per case.

    python tools/evogym_reference/speed.py [--seconds 5] [--cases Walker-v0 Carrier-v0 ...] [--sim-only] [--list]
"""

import argparse
import contextlib
import io
import json
import platform
import time

import evogym
import evogym.envs
import gymnasium as gym
import numpy as np
from evogym.envs.base import EvoGymBase

# (bench sim's case, EvoGym's id): the one-world cases of ``cuco-bench bench sim`` with the body W5
CASES = [
    ("walker_W5", "Walker-v0"),
    ("pusher_W5", "Pusher-v0"),
    ("climber_W5", "Climber-v0"),
    ("carrier_W5", "Carrier-v0"),
    ("beam_toppler_W5", "BeamToppler-v0"),
    ("obstacle_traverser_W5", "ObstacleTraverser-v0"),
    ("bridge_walker_W5", "BridgeWalker-v0"),
    ("traverser_W5", "Traverser-v0"),
]
W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]
EPISODE, WARMUP, BLOCK = 500, 20, 50


def time_steps(env_id, seconds, physics_only):
    """Environment steps per second of one EvoGym env (see the module docstring)."""
    wrapped = gym.make(env_id, body=np.array(W5))
    env = wrapped.unwrapped
    wrapped.reset(seed=0)
    n_act = int(env.get_actuator_indices("robot").size)
    phases = np.random.default_rng(0).uniform(0, 2 * np.pi, n_act)
    t = 0

    def step():
        nonlocal t
        action = np.clip(1.1 + 0.5 * np.sin(2 * np.pi * t / 20 + phases), 0.6, 1.6)
        with contextlib.redirect_stdout(io.StringIO()):  # EvoGym prints a line at an unstable step
            if physics_only:
                done = EvoGymBase.step(env, {"robot": action})
            else:
                _, _, term, trunc, _ = wrapped.step(action)
                done = term or trunc
        t += 1
        if done or t >= EPISODE:
            wrapped.reset(seed=0)
            t = 0

    for _ in range(WARMUP):
        step()
    n, start = 0, time.perf_counter()
    while True:
        for _ in range(BLOCK):
            step()
        n += BLOCK
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            break
    wrapped.close()
    return n / elapsed


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=5.0, help="time per case and figure (default 5)")
    p.add_argument("--cases", nargs="*", default=None, help="EvoGym ids (default: every case)")
    p.add_argument("--list", action="store_true", help="print each case's names, one JSON line each, and stop")
    p.add_argument("--sim-only", action="store_true", help="the physics step's figure only (env_steps_per_s: null)")
    a = p.parse_args(argv)
    for case, env_id in CASES:
        if a.list:
            print(json.dumps({"case": case, "world": env_id}))
            continue
        if a.cases and env_id not in a.cases:
            continue
        rec = {
            "bench": "evogym_speed",
            "case": case,
            "world": env_id,
            "body": "W5",
            "threads": 1,
            "sim_steps_per_s": round(time_steps(env_id, a.seconds, physics_only=True), 1),
            "env_steps_per_s": None if a.sim_only else round(time_steps(env_id, a.seconds, physics_only=False), 1),
            "evogym": getattr(evogym, "__version__", "2.0.0"),
            "python": platform.python_version(),
        }
        print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
