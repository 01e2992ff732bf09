"""The ``cuco-bench`` command line. ``cuco-bench --help`` lists the commands."""

from __future__ import annotations

import argparse
import sys

DEVICE_HELP = ("where the networks learn and act: auto (a GPU if torch sees one), cpu (default) or "
               "cuda[:N]; the simulator always runs on the CPU")


def build_parser() -> argparse.ArgumentParser:
    from .scales import DEFAULT_SCALE, SCALES
    scales = ", ".join(SCALES)
    p = argparse.ArgumentParser(
        prog="cuco-bench",
        description="cuco-bench: brain-body co-design of voxel-based soft robots (CuCo and its baselines) "
                    "on one simulator, one set of tasks and one budget.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    b = sub.add_parser("bench", help="measure throughput (env steps per second)",
                       description="Benchmarks. 'sim': the simulator alone, for the Walker W3/W5/W7 bodies, "
                                   "W5 in the Pusher and Climber worlds, and 64 Walker W5 worlds in one batch. "
                                   "'ppo': the baselines' PPO inner loop at paper settings on Walker W5, split "
                                   "into simulation, env overhead, policy inference and updates. 'cuco': one CuCo "
                                   "iteration at paper settings at each stage size (3x3, 5x5, 7x7). 'load': a busy machine: "
                                   "'ppo' and sim's one-world W5 cases beside a competing CPU-bound process it "
                                   "starts, with numba's default threads, one thread, and the parallel kernel "
                                   "forced.")
    b.add_argument("what", choices=["sim", "ppo", "cuco", "load"], help="what to benchmark")
    b.add_argument("--json", action="store_true", help="one JSON object per line")
    b.add_argument("--seconds", type=float, default=2.0, help="time per case (default 2)")
    b.add_argument("--case", action="append", help="run only this case (repeatable), e.g. walker_W5")
    b.add_argument("--profile", action="store_true", help="sim: also time each phase of the substep kernel")
    b.add_argument("--updates", type=int, default=None,
                   help="ppo: PPO updates to time (default 20); cuco: iterations per stage size (default 1); "
                        "load: PPO updates per mode (default 5)")
    b.add_argument("--device", default="cpu", help="ppo, cuco: " + DEVICE_HELP)
    b.set_defaults(func=lambda a: _cmd("cuco_bench.bench", "main_bench", a))

    t = sub.add_parser("tasks", help="list the tasks: design space, episode length, observation sizes")
    t.add_argument("--json", action="store_true", help="one JSON object per task")
    t.set_defaults(func=lambda a: _cmd("cuco_bench.rollout", "main_tasks", a))

    r = sub.add_parser("rollout", help="replay an action sequence on a body and print the outcome",
                       description="Replay ACTIONS (a .npy of shape steps x actuators, env units in [-1, 1]) "
                                   "on BODY (a JSON nested list, or a .npy) in TASK from its start. A shorter "
                                   "sequence ends the rollout early.")
    r.add_argument("--task", required=True, help="task name: walker, pusher, up_stepper, jumper, "
                                                  "platform_jumper, thrower, climber, lifter (or its id)")
    r.add_argument("--body", help="body file: JSON nested list (row 0 = top) or .npy "
                                   "(with --controller: default the controller's own body)")
    r.add_argument("--actions", help="actions .npy, shape (steps, actuators)")
    r.add_argument("--controller", help="a controller saved by 'cuco-bench train' (instead of --actions)")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument("--gif", help="also write a GIF of the rollout here")
    r.set_defaults(func=lambda a: _cmd("cuco_bench.rollout", "main_rollout", a))

    tr = sub.add_parser("train", help="train one body's controller with PPO (the baselines' inner loop)",
                        description="Train an MLP controller for BODY on TASK with PPO at a scale: the inner "
                                    "loop of the population baselines at that scale (paper: EvoGym's 1000 updates "
                                    "of 4 x 128 steps; the others: cuco-bench scales), and save it for "
                                    "'rollout --controller'.")
    tr.add_argument("--task", required=True, help="task name, e.g. walker")
    tr.add_argument("--body", required=True, help="body file: JSON nested list or .npy")
    tr.add_argument("--scale", default=DEFAULT_SCALE, help=f"{scales} (default {DEFAULT_SCALE})")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a PPO setting, e.g. num_updates=50")
    tr.add_argument("--device", default="cpu", help=DEVICE_HELP)
    tr.add_argument("--out", default="controller.pt", help="where to save the controller (default controller.pt)")
    tr.set_defaults(func=lambda a: _cmd("cuco_bench.rollout", "main_train", a))

    ru = sub.add_parser("run", help="run co-design experiments: (task, algorithm, seed) jobs",
                        description="Run every (task, algorithm, seed) job, in parallel with --jobs, under the "
                                    "scale's budget of env steps. Finished runs are skipped; --resume continues "
                                    "killed runs from their last checkpoint. Results go to "
                                    "RESULTS/<scale>/<task>/<algo>/seed-<n>/.")
    ru.add_argument("--algo", action="append", required=True, help="algorithm(s): see 'cuco-bench algorithms'; "
                                                                     "repeat or give a comma list")
    ru.add_argument("--task", action="append", required=True, help="task(s): see 'cuco-bench tasks'")
    ru.add_argument("--seeds", default="0", help="seeds: 3, 0-6 or 0,2,5 (default 0)")
    ru.add_argument("--scale", default=DEFAULT_SCALE, help=f"{scales} (default {DEFAULT_SCALE}); budgets: cuco-bench scales")
    ru.add_argument("--jobs", type=int, default=1, help="jobs run at once (default 1)")
    ru.add_argument("--workers", type=int, default=None,
                    help="processes per job for population training (default: cores / jobs)")
    ru.add_argument("--executor", default="local", help="local (process pool, default) or ray "
                                                         "(connects to RAY_ADDRESS, or starts a local Ray)")
    ru.add_argument("--device", default="cpu", help=DEVICE_HELP + " (a GPU run is seeded but not bit-reproducible)")
    ru.add_argument("--results", default="results", help="results directory (default ./results)")
    ru.add_argument("--resume", action="store_true", help="continue unfinished runs from their last checkpoint")
    ru.add_argument("--set", action="append", metavar="KEY=VALUE", help="override an algorithm setting")
    ru.add_argument("--checkpoint-interval", type=float, default=30.0,
                    help="seconds between checkpoints (default 30; 0: after every step)")
    ru.add_argument("--no-progress", action="store_true", help="no progress bars")
    ru.add_argument("--log", default="", metavar="FILE",
                    help="append one line per job step (env steps, scores, hours) to FILE, e.g. for background runs")
    ru.set_defaults(func=lambda a: _cmd("cuco_bench.commands", "main_run", a))

    sc = sub.add_parser("scales", help="each scale's budget and the settings it changes",
                        description="Each scale's budget of env steps per task (the same for every algorithm) "
                                    "and what it changes: CuCo's iterations per stage and rollout settings, the "
                                    "population methods' PPO updates per robot.")
    sc.set_defaults(func=lambda a: _cmd("cuco_bench.commands", "main_scales", a))

    al = sub.add_parser("algorithms", help="list the registered co-design algorithms")
    al.set_defaults(func=lambda a: _cmd("cuco_bench.commands", "main_algorithms", a))

    sh = sub.add_parser("show", help="a run's summary, a PNG of its best body and a GIF of it acting")
    sh.add_argument("run_dir", help="a run directory, e.g. results/small/walker/ga/seed-0")
    sh.add_argument("--out", help="where to write the PNG and GIF (default: the run directory)")
    sh.add_argument("--no-gif", action="store_true", help="skip the GIF (and the attention map)")
    sh.add_argument("--attention-step", type=int, default=50,
                    help="CuCo runs: plot the control policy's attention matrix at this step (default 50)")
    sh.set_defaults(func=lambda a: _cmd("cuco_bench.commands", "main_show", a))
    return p


def _cmd(module: str, func: str, args):
    import importlib
    return getattr(importlib.import_module(module), func)(args)


def main(argv=None) -> int:
    import signal

    from .runner import Stopped, _stop_on_signal, catch_stops_in_callbacks
    args = build_parser().parse_args(argv)
    # SIGTERM (timeout, schedulers) stops a command as Ctrl-C does: workers stopped, locks released
    previous = signal.signal(signal.SIGTERM, _stop_on_signal)
    catch_stops_in_callbacks()
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:  # bad input: one line naming the value and what would be valid
        print(f"cuco-bench: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Stopped):
        hint = " (unfinished runs continue from their last checkpoint with the same command and --resume)" \
            if args.command == "run" else ""
        print(f"cuco-bench: stopped{hint}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
