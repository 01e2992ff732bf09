"""The ``cuco-bench`` command line. ``cuco-bench --help`` lists the commands."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cuco-bench",
        description="cuco-bench: brain-body co-design of voxel-based soft robots (CuCo and its baselines) "
                    "on one simulator, one set of tasks and one budget.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    b = sub.add_parser("bench", help="measure throughput (env steps per second)",
                       description="Benchmarks. 'sim': the simulator alone, for the Walker W3/W5/W7 bodies, "
                                   "W5 in the Pusher and Climber worlds, and 64 Walker W5 worlds in one batch.")
    b.add_argument("what", choices=["sim"], help="what to benchmark")
    b.add_argument("--json", action="store_true", help="one JSON object per line")
    b.add_argument("--seconds", type=float, default=2.0, help="time per case (default 2)")
    b.add_argument("--case", action="append", help="run only this case (repeatable), e.g. walker_W5")
    b.add_argument("--profile", action="store_true", help="also time each phase of the substep kernel")
    b.set_defaults(func=lambda a: __import__("cuco_bench.bench", fromlist=["main_bench"]).main_bench(a))
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:  # bad input: one line naming the value and what would be valid
        print(f"cuco-bench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
