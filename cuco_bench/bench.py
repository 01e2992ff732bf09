"""Benchmarks: ``cuco-bench bench sim`` measures simulator throughput (environment steps per second).

Each case steps its worlds one environment step per call, as an environment does (so the figure
includes the Python call and the action checks), under sine controllers, restarting an episode
every 500 steps or at an unstable step. One world runs on one thread; the 64-world batch on all.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import subprocess
import sys
import time

import numba
import numpy as np
from numba import njit

from .envs import VoxelVectorEnv
from .errors import UserError
from .registry import resolve_algorithm, resolve_task
from .sim import BatchSim, task_world
from .sim import kernels as K

BODIES = {  # the reference bodies W3, W5, W7 (tests/data/evogym-behaviour.json)
    "W3": [[1, 1, 1], [3, 2, 3], [4, 0, 4]],
    "W5": [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]],
    "W7": [
        [1, 1, 1, 1, 1, 1, 1],
        [3, 3, 3, 2, 3, 3, 3],
        [3, 3, 3, 2, 3, 3, 3],
        [3, 3, 3, 2, 3, 3, 3],
        [4, 4, 4, 0, 4, 4, 4],
        [4, 4, 4, 0, 4, 4, 4],
        [4, 4, 4, 0, 4, 4, 4],
    ],
}

SIM_CASES = [  # (case, task whose world it steps, body, number of worlds, threads: 1 or all)
    ("walker_W3", "walker", "W3", 1, 1),
    ("walker_W5", "walker", "W5", 1, 1),
    ("walker_W7", "walker", "W7", 1, 1),
    ("pusher_W5", "pusher", "W5", 1, 1),
    ("climber_W5", "climber", "W5", 1, 1),
    ("carrier_W5", "carrier", "W5", 1, 1),  # objects: a box to carry
    ("beam_toppler_W5", "beam_toppler", "W5", 1, 1),  # objects: a beam on a pedestal
    ("obstacle_traverser_W5", "obstacle_traverser", "W5", 1, 1),  # terrain: a long run of uneven ground
    ("bridge_walker_W5", "bridge_walker", "W5", 1, 1),  # one big object: a soft bridge pinned at its ends
    ("traverser_W5", "traverser", "W5", 1, 1),  # many objects: a pile of rubble
    ("walker_W5_x64", "walker", "W5", 64, 0),
]


def _run_case(task: str, body: str, n_worlds: int, seconds: float, seed: int = 0, parallel=None) -> dict:
    world = resolve_task(task).world_map()
    sim = BatchSim([task_world(world, BODIES[body]) for _ in range(n_worlds)])
    sim.parallel = parallel
    rng = np.random.default_rng(seed)
    n_act = sim.n_actuators(0)
    phases = rng.uniform(0, 2 * np.pi, size=(n_worlds, n_act))
    t_ep = np.zeros(n_worlds, dtype=np.int64)

    def step():
        acts = np.clip(1.1 + 0.5 * np.sin(2 * np.pi * t_ep[:, None] / 20 + phases), 0.6, 1.6)
        unstable = sim.step(acts.ravel())
        t_ep[:] += 1
        done = unstable | (t_ep >= 500)
        if done.any():
            sim.reset(np.flatnonzero(done))
            t_ep[done] = 0
        return int(unstable.sum())

    for _ in range(20):  # compile and warm up
        step()
    n, n_unstable = 0, 0
    start = time.perf_counter()
    while True:
        for _ in range(50):
            n_unstable += step()
        n += 50
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            break
    return {
        "env_steps_per_s": n * n_worlds / elapsed,
        "calls_per_s": n / elapsed,
        "us_per_call": elapsed / n * 1e6,
        "steps": n * n_worlds,
        "unstable_steps": n_unstable,
        "points_per_world": int(sim.w_nmov[0]),
        "springs_per_world": int(sim.w_spr[1]),
    }


def bench_sim(seconds: float = 2.0, cases=None) -> list[dict]:
    """Run the simulator benchmark cases; returns one record per case."""
    out = []
    known = [c[0] for c in SIM_CASES]
    unknown = [c for c in (cases or []) if c not in known]
    if unknown:
        raise UserError(f"unknown benchmark case {unknown[0]!r}; valid cases: {', '.join(known)}")
    all_threads = numba.config.NUMBA_NUM_THREADS
    for case, task, body, n_worlds, threads in SIM_CASES:
        if cases and case not in cases:
            continue
        numba.set_num_threads(all_threads if threads == 0 else threads)
        try:
            rec = _run_case(task, body, n_worlds, seconds)
        finally:
            numba.set_num_threads(all_threads)
        out.append(
            {
                "bench": "sim",
                "case": case,
                "world": resolve_task(task).world,
                "body": body,
                "worlds": n_worlds,
                "threads": all_threads if threads == 0 else threads,
                **rec,
            }
        )
    return out


def profile_substep(task: str = "walker", body: str = "W5", repeats: int = 20000) -> dict:
    """Microseconds per substep spent in each phase of the kernel, for one world of ``task``."""
    world = resolve_task(task).world
    sim = BatchSim([task_world(resolve_task(task).world_map(), BODIES[body])])
    rng = np.random.default_rng(0)
    ph = rng.uniform(0, 2 * np.pi, sim.n_actuators(0))
    for k in range(100):  # a moving, deformed state in contact with the ground
        sim.step(np.clip(1.1 + 0.5 * np.sin(2 * np.pi * k / 20 + ph), 0.6, 1.6))
    s, sx = sim, sim.scratch
    p0, p1, s0, s1 = 0, int(sim.w_nmov[0]), 0, int(sim.w_spr[1])
    cargs = (
        s.contact_object_boxes,
        s.w_vox,
        s.w_obj,
        s.vox_pts,
        s.vox_surf,
        s.vox_ab,
        s.vox_rc,
        s.vox_surface,
        s.obj_vox,
        s.obj_robot,
        s.obj_nsurf,
        s.tvox_pts,
        s.tvox_surf,
        s.tvox_ab,
        s.w_grid,
        s.w_gw,
        s.w_gh,
        s.cell_tvox,
        s.w_vert,
        s.vert_start,
        s.vert_items,
        s.contact_bins,
    )

    @njit
    def contacts(n, pos, vtrue, cf, bb, *a):
        for _ in range(n):
            cf[:] = 0.0
            K.contact_kernel(0, pos, vtrue, cf, bb, *a)

    @njit
    def relax(n, pos, sa, sb, goal, leq, s0, s1):
        for _ in range(n):
            K.relax_kernel(pos, sa, sb, goal, leq, s0, s1)

    @njit
    def rk4(n, pos, vel, xs, vs, acc, kx, kv, cf, p0, p1, s0, s1, sa, sb, leq, ks):
        for _ in range(n):
            x, v = pos.copy(), vel.copy()
            K.rk4_kernel(p0, p1, x, v, xs, vs, acc, kx, kv, cf, s0, s1, sa, sb, leq, ks)

    @njit
    def limits(n, pos, delta, p0, p1, s0, s1, sa, sb, L0, r0, r1, rigid, pinned):
        for _ in range(n):
            K.limits_kernel(p0, p1, pos.copy(), delta, s0, s1, sa, sb, L0, r0, r1, rigid, pinned)

    cf = np.zeros_like(s.pos)
    phases = {
        "contacts": lambda n: contacts(n, s.pos, s.vtrue, cf, s.contact_boxes, *cargs),
        "relaxation": lambda n: relax(n, s.pos, s.sa, s.sb, s.goal, s.leq, s0, s1),
        "rk4": lambda n: rk4(
            n, s.pos, s.vel, sx[0], sx[1], sx[2], sx[3], sx[4], cf, p0, p1, s0, s1, s.sa, s.sb, s.leq, s.ks
        ),
        "strain_limits": lambda n: limits(
            n, s.pos, sx[5], p0, p1, s0, s1, s.sa, s.sb, s.L0, 0, len(s.rigid), s.rigid, s.pinned
        ),
    }
    out = {"bench": "sim_profile", "case": f"{world}/{body}", "unit": "us_per_substep"}
    for name, f in phases.items():
        f(10)
        t = time.perf_counter()
        f(repeats)
        out[name] = (time.perf_counter() - t) / repeats * 1e6
    t = time.perf_counter()
    for _ in range(200):
        sim.step(None, n_steps=10)
    out["whole_substep"] = (time.perf_counter() - t) / (200 * 10 * 30) * 1e6
    t = time.perf_counter()
    for _ in range(2000):
        sim.step(np.ones(sim.n_actuators(0)), n_steps=0)
    out["python_call_per_env_step"] = (time.perf_counter() - t) / 2000 * 1e6
    return out


def bench_ppo(updates: int = 20, seed: int = 0, parallel=None, device="cpu") -> dict:
    """The baselines' inner loop at paper settings (4 envs x 128 steps, 4 epochs x 4 minibatches) on
    Walker W5: env steps per second, and where the time goes. ``parallel``: the simulator's choice of
    threads (None: from the work, see :data:`cuco_bench.sim.batch.PARALLEL_MIN_WORK`)."""
    import torch  # (import cost: torch, which bench sim does without)

    # (import cost: torch)
    from .rl.controller import controller_config
    from .rl.policy import MLPActorCritic  # (the same)
    from .rl.ppo import PPO  # (the same)

    torch.set_num_threads(1)
    cfg = controller_config("paper")
    env = VoxelVectorEnv("walker", [BODIES["W5"]] * cfg.num_envs)
    env.batch.sim.parallel = parallel
    policy = MLPActorCritic(env.single_observation_space.shape[0], env.single_action_space.shape[0])
    ppo = PPO(env, policy, cfg, seed=seed, device=device)
    ppo.iteration()  # warm-up (compilation, allocator)
    ppo.timings = type(ppo.timings)()
    for _ in range(updates):
        ppo.iteration()
    t = ppo.timings.as_dict()
    total = t["seconds"]
    shares = {
        f"{k[:-2]}_share": t[k] / total
        for k in ("simulation_s", "env_overhead_s", "policy_inference_s", "update_s", "other_s")
    }
    return {
        "bench": "ppo",
        "case": "walker_W5_paper_inner_loop",
        "updates": updates,
        "device": str(ppo.device),
        "num_envs": cfg.num_envs,
        "num_steps": cfg.num_steps,
        **t,
        **shares,
    }


LOAD_MODES = (  # (label, numba threads: 0 = all, the simulator's choice of threads)
    ("default", 0, None),
    ("one_thread", 1, None),
    ("forced_parallel", 0, True),
)


# bench load's competing CPU-bound process: a busy loop that ends when its parent does (a benchmark
# killed with SIGKILL cannot stop it)
COMPETITOR = """import os, sys
parent = int(sys.argv[1])
while os.getppid() == parent:
    for _ in range(100000):
        pass
"""


def bench_load(seconds: float = 2.0, updates: int = 5) -> list[dict]:
    """A busy machine: with one competing CPU-bound process running (started here, stopped at the end),
    ``bench ppo`` and ``bench sim``'s one-world Walker and Pusher W5 cases with numba's default threads
    (the simulator choosing from the work), with one thread, and with the parallel kernel forced (what
    every call did before the choice): env steps per second of each, in the same conditions."""
    hog = subprocess.Popen([sys.executable, "-c", COMPETITOR, str(os.getpid())])
    all_threads = numba.config.NUMBA_NUM_THREADS
    out = []
    try:
        time.sleep(0.5)
        cases = [("sim", c) for c in ("walker_W5", "pusher_W5")] + [("ppo", "walker_W5_paper_inner_loop")]
        for what, case in cases:
            rec = {"bench": "load", "what": what, "case": case, "threads": all_threads}
            for label, threads, parallel in LOAD_MODES:
                numba.set_num_threads(all_threads if threads == 0 else threads)
                if what == "sim":
                    _, task, body, n_worlds, _ = next(c for c in SIM_CASES if c[0] == case)
                    rec[label] = _run_case(task, body, n_worlds, seconds, parallel=parallel)["env_steps_per_s"]
                else:
                    rec[label] = bench_ppo(updates, parallel=parallel)["env_steps_per_s"]
            rec["default_vs_one_thread"] = rec["default"] / rec["one_thread"]
            rec["forced_parallel_vs_one_thread"] = rec["forced_parallel"] / rec["one_thread"]
            out.append(rec)
    finally:
        hog.kill()
        hog.wait()
        numba.set_num_threads(all_threads)
    return out


def matmul_rate(m: int = 1024 * 49, k: int = 64, n: int = 128, reps: int = 20, device="cpu") -> float:
    """The machine's fp32 matrix-product rate (GFLOP/s) on torch's current threads (or a GPU): torch.mm
    of an (m, k) by a (k, n) matrix, the shape of the update's widest products (a minibatch's 1,024
    samples x 49 tokens into the 128-wide feed-forward layer), into a preallocated output; the median of
    ``reps`` products after a warm-up."""
    import torch  # (import cost: torch, which bench sim does without)

    dev = torch.device(device)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
    a, b = torch.randn(m, k, device=dev), torch.randn(k, n, device=dev)
    c = torch.empty(m, n, device=dev)
    for _ in range(3):
        torch.mm(a, b, out=c)
    ts = []
    for _ in range(reps):
        sync()
        t = time.perf_counter()
        torch.mm(a, b, out=c)
        sync()
        ts.append(time.perf_counter() - t)
    return 2 * m * k * n / sorted(ts)[len(ts) // 2] / 1e9


def update_flops(ppo, rollout) -> float:
    """The floating-point operations of ``ppo``'s update on ``rollout``: torch's FLOP counter
    (torch.utils.flop_counter.FlopCounterMode: the matrix products, 2 m n k each, forward and
    backward; elementwise work is not counted, nor is the CPU flash-attention kernel, which CuCo's
    update does not use) over one epoch of minibatches, replayed on a copy of the policy and
    optimiser, times the epochs. The run itself is left as it was (torch's generator included)."""
    import torch  # (import cost: torch, which bench sim does without)
    from torch.utils.flop_counter import FlopCounterMode  # (import cost: torch)

    twin = copy.copy(ppo)
    twin.policy = copy.deepcopy(ppo.policy)
    twin.optimizer = torch.optim.Adam(twin.policy.parameters(), lr=ppo.cfg.lr, eps=ppo.cfg.adam_eps, foreach=True)
    twin.cfg = dataclasses.replace(ppo.cfg, epochs=1)
    twin.timings = type(ppo.timings)()
    rng = torch.get_rng_state()
    try:
        with FlopCounterMode(display=False) as counter:
            twin.update(rollout)
    finally:
        torch.set_rng_state(rng)
    return float(counter.get_total_flops()) * ppo.cfg.epochs


def bench_cuco(iterations: int = 1, sizes=(3, 5, 7), task: str = "walker", device="cpu") -> list[dict]:
    """One CuCo iteration at paper settings (2048 steps x 4 envs, 8 epochs x 8 minibatches) at each stage
    size: env steps per second, split into simulation, env overhead, policy inference and PPO update;
    and the update's achieved GFLOP/s (the last iteration's, FLOPs from :func:`update_flops`) beside
    the machine's fp32 matrix-product rate on the same threads (:func:`matmul_rate`)."""
    import torch  # (import cost: torch, which bench sim does without)

    from .algorithm import Context  # (import cost: torch)

    cuco = resolve_algorithm("cuco")  # the plugin, through the registry

    torch.set_num_threads(1)
    out = []
    for size in sizes:
        cfg = dataclasses.replace(cuco.Config.preset("paper"), stage_sizes=str(size))
        algo = cuco(task, cfg, 0, Context(task, 10**12, "paper", device=device))
        seen = {}
        real_update = algo.ppo.update

        def update(rollout, real_update=real_update, seen=seen):  # keep the last rollout for the FLOP count
            seen["rollout"] = rollout
            return real_update(rollout)

        algo.ppo.update = update
        for _ in range(iterations):
            before = algo.ppo.timings.update
            algo.step()
            last_update_s = algo.ppo.timings.update - before
        del algo.ppo.update
        t = algo.ppo.timings.as_dict()
        total = t["seconds"]
        flops = update_flops(algo.ppo, seen["rollout"])
        minibatches = cfg.epochs * cfg.minibatches
        out.append(
            {
                "bench": "cuco",
                "case": f"{task}_{size}x{size}",
                "size": size,
                "iterations": iterations,
                "device": str(algo.ppo.device),
                **t,
                "seconds_per_iteration": total / iterations,
                **{
                    f"{k[:-2]}_share": t[k] / total
                    for k in ("simulation_s", "env_overhead_s", "policy_inference_s", "update_s", "other_s")
                },
                "threads": torch.get_num_threads(),
                "update_minibatches": minibatches,
                "update_ms_per_minibatch": 1000 * last_update_s / minibatches,
                "update_gflop_per_minibatch": flops / minibatches / 1e9,
                "update_gflops_per_s": flops / last_update_s / 1e9,
                "matmul_gflops_per_s": matmul_rate(device=algo.ppo.device),
            }
        )
    return out


def run_bench(
    what: str, seconds: float = 2.0, cases=None, profile: bool = False, updates=None, device="cpu"
) -> list[dict]:
    """The records of ``cuco-bench bench WHAT`` (sim, ppo, cuco or load)."""
    if what == "ppo":
        return [bench_ppo(updates=updates or 20, device=device)]
    if what == "cuco":
        return bench_cuco(iterations=updates or 1, device=device)
    if what == "load":
        return bench_load(seconds=seconds, updates=updates or 5)
    if what != "sim":
        raise UserError(f"unknown benchmark {what!r}; valid: sim, ppo, cuco, load")
    records = bench_sim(seconds=seconds, cases=cases)
    if profile:  # the phases of each one-world case asked for (default: Walker W5)
        for case in [r["case"] for r in records if r["worlds"] == 1] if cases else ["walker_W5"]:
            _, task, body, _, _ = next(c for c in SIM_CASES if c[0] == case)
            records.append(profile_substep(task, body))
    return records


def format_record(r: dict) -> str:
    """A benchmark record as the lines ``cuco-bench bench`` prints."""

    def shares():
        return [
            f"  {k:<17} {r[k + '_s']:7.2f} s  {100 * r[k + '_share']:5.1f} %"
            for k in ("simulation", "env_overhead", "policy_inference", "update", "other")
        ]

    if r["bench"] == "cuco":
        return "\n".join(
            [
                f"CuCo iteration at {r['size']}x{r['size']} (Walker, 2048 x 4 steps, 8 x 8 minibatches, "
                f"networks on {r['device']}): {r['seconds_per_iteration']:.1f} s, {r['env_steps_per_s']:.0f} env steps/s",
                *shares(),
                f"  update: {r['update_ms_per_minibatch']:.0f} ms and {r['update_gflop_per_minibatch']:.2f} GFLOP "
                f"per minibatch (the update's time / {r['update_minibatches']}; torch's FLOP counter: matrix "
                f"products, forward and backward), {r['update_gflops_per_s']:.1f} GFLOP/s on "
                f"{r['device'] if r['device'] != 'cpu' else str(r['threads']) + ' thread(s)'}; fp32 torch.mm "
                f"(50176 x 64)(64 x 128) {r['matmul_gflops_per_s']:.1f} GFLOP/s: "
                f"{100 * r['update_gflops_per_s'] / r['matmul_gflops_per_s']:.0f} % of it",
            ]
        )
    if r["bench"] == "ppo":
        return "\n".join(
            [
                f"PPO inner loop, Walker W5, {r['num_envs']} envs x {r['num_steps']} steps, "
                f"{r['updates']} updates, update on {r['device']}: {r['env_steps_per_s']:.0f} env steps/s",
                *shares(),
            ]
        )
    if r["bench"] == "load":
        return (
            f"{r['what']} {r['case']} beside one competing process: {r['default']:.0f} env steps/s with "
            f"numba's {r['threads']} threads (the simulator choosing), {r['one_thread']:.0f} with one "
            f"thread: {100 * r['default_vs_one_thread']:.0f} %; parallel kernel forced "
            f"{r['forced_parallel']:.0f} ({100 * r['forced_parallel_vs_one_thread']:.0f} %)"
        )
    if r["bench"] == "sim":
        return (
            f"{r['case']:>21}  {r['worlds']:>3} world(s) {r['threads']} thread(s)  "
            f"{r['env_steps_per_s']:>9.0f} env steps/s  ({r['us_per_call']:.0f} us per call)"
        )
    return "  ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items())
