"""CuCo against the official implementation's own learning curve: Table 2's settings on Pusher's
first stage (3x3), evaluation and training score every 10 iterations beside the numbers of the
official run ``CuCo_Pusher-v0_seed_101/stage_3/fitness_log3.csv`` (Yuxing-Wang-THU/ModularEvoGym)
and the mean of the four official seeds (``reports/data/official_cuco_pusher.csv``).

``python -m cuco_bench.reports.cuco_vs_official [--iterations 120]`` runs it (about 25 minutes on one core here);
``--run campaign/paper/pusher/cuco/seed-0`` reads the same numbers from the first stage of a
paper-scale run instead (the campaign's run is this very computation: the same seed, settings and
3x3 stage), so no compute is spent twice. Either way it prints the table and writes
``published/validation/cuco_pusher_3x3.md``. docs/validation.md holds a run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from cuco_bench.atomic import atomic_write_bytes
from cuco_bench.errors import UserError

from .campaign_runs import official_runs, read_run
from .paper import split_method

# official log, 3x3 stage of Pusher, seed 101: iteration -> (deterministic evaluation, training score)
OFFICIAL_PUSHER_3X3 = {
    10: (0.058, -0.027),
    20: (0.052, -0.009),
    30: (0.106, 0.214),
    40: (0.091, 0.042),
    50: (0.014, -0.036),
    60: (0.079, 0.161),
    70: (0.150, 0.250),
    80: (0.161, 0.428),
    90: (0.161, 0.516),
    100: (0.969, 0.507),
    110: (0.251, 0.548),
    120: (1.375, 0.758),
    130: (1.276, 1.098),
    140: (1.989, 0.884),
    150: (1.883, 1.649),
}


def run(iterations: int = 120, seed: int = 0):
    # (import cost: torch and the CuCo plugin, only when it trains; --run reads a run)
    import torch
    from cuco_bench.algorithms.cuco import CuCo, CuCoConfig  # (the same)

    from cuco_bench.algorithm import Context  # (the same)

    torch.set_num_threads(1)
    cfg = dataclasses.replace(CuCoConfig.preset("paper"), stage_sizes="3", eval_interval=10)
    algo = CuCo("pusher", cfg, seed, Context("pusher", 10**12, "paper"))
    t0 = time.time()
    for i in range(1, iterations + 1):
        rec = algo.step()
        if i % 10 == 0:
            yield i, rec, time.time() - t0


def from_run(path, iterations: int):
    """The same records, read from the 3x3 stage of a paper-scale CuCo run directory on Pusher."""
    run = read_run(Path(path))
    if run is None:
        raise UserError(f"{path} has no progress rows")
    cfg = run["config"]

    if cfg.get("task") != "pusher" or split_method(cfg.get("algo", ""))[0] != "cuco" or cfg.get("scale") != "paper":
        raise UserError(f"{path} is not a paper-scale CuCo run on Pusher ({json.dumps(cfg)[:120]})")
    rows = [r for r in run["rows"] if int(float(r["size"])) == 3]
    for r in rows[:iterations]:
        i = int(float(r["iteration"]))
        if i % 10 == 0:
            rec = {k: float(r[k]) for k in ("design_success", "eval_score", "train_score")}
            yield i, rec, float(r["wall_time"])


def official_mean(iteration: int) -> float:
    """The four official seeds' mean deterministic evaluation at this iteration of the 3x3 stage."""
    vals = [dict((it, e) for it, e, _ in st[3]).get(iteration) for st in official_runs().values()]
    vals = [v for v in vals if v is not None]
    return sum(vals) / len(vals) if vals else float("nan")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="CuCo on Pusher 3x3 at Table 2's settings vs the official run's log.")
    p.add_argument("--iterations", type=int, default=120)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--run",
        default=None,
        help="read the first stage of this paper-scale CuCo Pusher run directory instead of running it",
    )
    p.add_argument("--out", default="published/validation")
    a = p.parse_args(argv)
    lines = [
        "| iteration | env steps | design success | eval (ours) | eval (official 101) | eval (official, mean of 4) "
        "| train (ours) | train (official 101) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    records = from_run(a.run, a.iterations) if a.run else run(a.iterations, a.seed)
    for i, rec, dt in records:
        off = OFFICIAL_PUSHER_3X3.get(i, (float("nan"), float("nan")))
        line = (
            f"| {i} | {i * 8192:,} | {rec['design_success']:.2f} | {rec['eval_score']:.3f} | {off[0]:.3f} | "
            f"{official_mean(i):.3f} | {rec['train_score']:.3f} | {off[1]:.3f} |"
        )
        lines.append(line)
        print(line, f"({dt:.0f} s)", flush=True)

    out = Path(a.out) / "cuco_pusher_3x3.md"
    atomic_write_bytes(
        out, ("# CuCo vs the official run, Pusher 3x3, Table 2's settings\n\n" + "\n".join(lines) + "\n").encode()
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
