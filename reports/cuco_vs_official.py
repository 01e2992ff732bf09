"""CuCo against the official implementation's own learning curve: Table 2's settings on Pusher's
first stage (3x3), evaluation and training score every 10 iterations beside the numbers of the
official run ``CuCo_Pusher-v0_seed_101/stage_3/fitness_log3.csv`` (Yuxing-Wang-THU/ModularEvoGym).

``python -m reports.cuco_vs_official [--iterations 120]`` (about 25 minutes on one core here) prints
the table and writes ``reports/out/validation/cuco_pusher_3x3.md``. docs/validation.md holds a run.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

# official log, 3x3 stage of Pusher, seed 101: iteration -> (deterministic evaluation, training score)
OFFICIAL_PUSHER_3X3 = {
    10: (0.058, -0.027), 20: (0.052, -0.009), 30: (0.106, 0.214), 40: (0.091, 0.042), 50: (0.014, -0.036),
    60: (0.079, 0.161), 70: (0.150, 0.250), 80: (0.161, 0.428), 90: (0.161, 0.516), 100: (0.969, 0.507),
    110: (0.251, 0.548), 120: (1.375, 0.758), 130: (1.276, 1.098), 140: (1.989, 0.884), 150: (1.883, 1.649),
}


def run(iterations: int = 120, seed: int = 0):
    import torch

    from algorithms.cuco import CuCo, CuCoConfig
    from cuco_bench.algorithm import Context

    torch.set_num_threads(1)
    cfg = dataclasses.replace(CuCoConfig.preset("paper"), stage_sizes="3", eval_interval=10)
    algo = CuCo("pusher", cfg, seed, Context("pusher", 10 ** 12, "paper"))
    t0 = time.time()
    for i in range(1, iterations + 1):
        rec = algo.step()
        if i % 10 == 0:
            yield i, rec, time.time() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="CuCo on Pusher 3x3 at Table 2's settings vs the official run's log.")
    p.add_argument("--iterations", type=int, default=120)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="reports/out/validation")
    a = p.parse_args(argv)
    lines = ["| iteration | env steps | design success | eval (ours) | eval (official) | train (ours) | "
             "train (official) |", "|---|---|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    for i, rec, dt in run(a.iterations, a.seed):
        off = OFFICIAL_PUSHER_3X3.get(i, (float("nan"), float("nan")))
        line = (f"| {i} | {i * 8192:,} | {rec['design_success']:.2f} | {rec['eval_score']:.3f} | {off[0]:.3f} | "
                f"{rec['train_score']:.3f} | {off[1]:.3f} |")
        lines.append(line)
        print(line, f"({dt:.0f} s)", flush=True)
    from cuco_bench.store import atomic_write_bytes
    out = Path(a.out) / "cuco_pusher_3x3.md"
    atomic_write_bytes(out, ("# CuCo vs the official run, Pusher 3x3, Table 2's settings\n\n" + "\n".join(lines) + "\n").encode())
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
