"""cuco-bench's simulator beside EvoGym's on the same cases, in paired turns: the table of docs/performance.md.

Runs ``speed.py`` (EvoGym itself, in the EvoGym virtual environment) and ``cuco-bench bench sim`` (in the
project's) on one case right after the other, the order swapped every round, ``--rounds`` times, and
prints a Markdown table of each one's median env steps/s over the rounds (ours with its range) and
the median of the rounds' ratios. A machine whose speed drifts over seconds moves both figures of a
pair alike, so the ratio of a pair is steadier than either figure. Both run one thread on one core;
pause anything else that runs (``make campaign-pause``) around it, since a busy core moves every figure.
It needs only the standard library, so any Python runs it; it imports neither ``evogym`` nor
``cuco_bench``.

    python tools/evogym_reference/compare_speed.py --evogym-python /work/evogym-venv/bin/python \\
        [--cuco-bench .venv/bin/cuco-bench] [--rounds 3] [--seconds 3] [--cases Carrier-v0 ...]
"""

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def json_lines(cmd):
    """The JSON objects a command prints, one per line (other lines, such as EvoGym's banner, skipped)."""
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--evogym-python", required=True, help="the EvoGym venv's python (README.md beside this file)")
    p.add_argument("--cuco-bench", default=".venv/bin/cuco-bench", help="cuco-bench (default .venv/bin/cuco-bench)")
    p.add_argument("--rounds", type=int, default=3, help="rounds of both (default 3)")
    p.add_argument("--seconds", type=float, default=3.0, help="time per case and figure (default 3)")
    p.add_argument("--cases", nargs="*", default=None, help="EvoGym ids (default: every case of speed.py)")
    args = p.parse_args(argv)
    if args.rounds < 1 or args.seconds <= 0:
        p.error(f"--rounds must be at least 1 and --seconds positive, got {args.rounds} and {args.seconds}")

    evogym_cmd = [args.evogym_python, str(HERE / "speed.py"), "--seconds", str(args.seconds), "--sim-only"]
    ours_cmd = [args.cuco_bench, "bench", "sim", "--json", "--seconds", str(args.seconds)]
    listed = json_lines([*evogym_cmd, "--list"])  # bench sim's case and EvoGym's id of each
    worlds = {rec["case"]: rec["world"] for rec in listed if not args.cases or rec["world"] in args.cases}
    cases = list(worlds)
    if not cases:
        p.error(f"--cases {' '.join(args.cases)}: none known; valid: {', '.join(r['world'] for r in listed)}")
    ours, theirs, ratios, shape = {}, {}, {}, {}
    for r in range(args.rounds):
        for case in cases:
            turns = [("theirs", [*evogym_cmd, "--cases", worlds[case]]), ("ours", [*ours_cmd, "--case", case])]
            for who, cmd in turns[:: 1 if r % 2 == 0 else -1]:
                (rec,) = json_lines(cmd)
                if who == "theirs":
                    theirs.setdefault(case, []).append(rec["sim_steps_per_s"])
                else:
                    ours.setdefault(case, []).append(rec["env_steps_per_s"])
                    shape[case] = (rec["points_per_world"], rec["springs_per_world"])
            ratios.setdefault(case, []).append(ours[case][-1] / theirs[case][-1])
        print(f"round {r + 1} of {args.rounds} done", file=sys.stderr, flush=True)

    print(
        "| case | moving points, springs | ours, env steps/s | EvoGym `sim` | ours ÷ EvoGym (median of pairs, range) |"
    )
    print("|---|---|---|---|---|")
    for case in cases:
        o, e, q = ours[case], theirs[case], ratios[case]
        points, springs = shape[case]
        print(
            f"| {case} | {points}, {springs:,} | {statistics.median(o):,.0f} ({min(o):,.0f}–{max(o):,.0f}) | "
            f"{statistics.median(e):,.0f} | ×{statistics.median(q):.1f} (×{min(q):.1f}–×{max(q):.1f}) |"
        )


if __name__ == "__main__":
    main()
