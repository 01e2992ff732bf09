"""The ``cuco-bench`` command line, all of it: the parser, and one thin handler per command that reads
its arguments, calls the library and prints. ``cuco-bench --help`` lists the commands.

Each handler imports what it calls inside its own body (import cost): torch, numba and gymnasium take
about 2 s to load, so ``cuco-bench --help``, ``queue status`` and ``scales`` start without them."""

from __future__ import annotations

import argparse
import json
import re
import sys

from .atomic import check_output_file
from .errors import UserError

DEVICE_HELP = (
    "where the networks learn and act: auto (a GPU if torch sees one), cpu (default) or "
    "cuda[:N]; the simulator always runs on the CPU"
)


def build_parser() -> argparse.ArgumentParser:
    from .queue.entries import LINE_FORMAT
    from .scales import DEFAULT_SCALE, SCALES

    scales = ", ".join(SCALES)
    p = argparse.ArgumentParser(
        prog="cuco-bench",
        description="cuco-bench: brain-body co-design of voxel-based soft robots (CuCo and its baselines) "
        "on one simulator, one set of tasks and one budget.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    b = sub.add_parser(
        "bench",
        help="measure throughput (env steps per second)",
        description="Benchmarks. 'sim': the simulator alone, for the Walker W3/W5/W7 bodies, "
        "W5 in the worlds of Pusher, Climber and five of EvoGym's other tasks (objects, uneven ground, a "
        "bridge, rubble), and 64 Walker W5 worlds in one batch (--case NAME: one of them; a bad name lists "
        "them all). "
        "'ppo': the baselines' PPO inner loop at paper settings on Walker W5, split "
        "into simulation, env overhead, policy inference and updates. 'cuco': one CuCo "
        "iteration at paper settings at each stage size (3x3, 5x5, 7x7). 'load': a busy machine: "
        "'ppo' and sim's one-world W5 cases beside a competing CPU-bound process it "
        "starts, with numba's default threads, one thread, and the parallel kernel "
        "forced.",
    )
    b.add_argument("what", choices=["sim", "ppo", "cuco", "load"], help="what to benchmark")
    b.add_argument("--json", action="store_true", help="one JSON object per line")
    b.add_argument("--seconds", type=float, default=2.0, help="time per case (default 2)")
    b.add_argument("--case", action="append", help="run only this case (repeatable), e.g. walker_W5")
    b.add_argument("--profile", action="store_true", help="sim: also time each phase of the substep kernel")
    b.add_argument(
        "--updates",
        type=int,
        default=None,
        help="ppo: PPO updates to time (default 20); cuco: iterations per stage size (default 1); "
        "load: PPO updates per mode (default 5)",
    )
    b.add_argument("--device", default="cpu", help="ppo, cuco: " + DEVICE_HELP)
    b.set_defaults(func=cmd_bench)

    t = sub.add_parser(
        "tasks", help="list the tasks: suites, EvoGym id, design space, episode length, observation sizes, steps/s"
    )
    t.add_argument("--json", action="store_true", help="one JSON object per task")
    t.add_argument("--no-speed", action="store_true", help="leave out the steps/s column (it steps each task)")
    t.set_defaults(func=cmd_tasks)

    r = sub.add_parser(
        "rollout",
        help="replay an action sequence on a body and print the outcome",
        description="Replay ACTIONS (a .npy of shape steps x actuators, env units in [-1, 1]) "
        "on BODY (a JSON nested list, or a .npy) in TASK from its start. A shorter "
        "sequence ends the rollout early.",
    )
    r.add_argument(
        "--task",
        required=True,
        help="task name: walker, pusher, up_stepper, jumper, platform_jumper, thrower, climber, lifter (or its id)",
    )
    r.add_argument(
        "--body",
        help="body file: JSON nested list (row 0 = top) or .npy (with --controller: default the controller's own body)",
    )
    r.add_argument("--actions", help="actions .npy, shape (steps, actuators)")
    r.add_argument("--controller", help="a controller saved by 'cuco-bench train' (instead of --actions)")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument("--gif", help="also write a GIF of the rollout here")
    r.set_defaults(func=cmd_rollout)

    tr = sub.add_parser(
        "train",
        help="train one body's controller with PPO (the baselines' inner loop)",
        description="Train an MLP controller for BODY on TASK with PPO at a scale: the inner "
        "loop of the population baselines at that scale (paper: EvoGym's 1001 updates "
        "of 4 x 128 steps; the others: cuco-bench scales), and save it for "
        "'rollout --controller'.",
    )
    tr.add_argument("--task", required=True, help="task name, e.g. walker")
    tr.add_argument("--body", required=True, help="body file: JSON nested list or .npy")
    tr.add_argument("--scale", default=DEFAULT_SCALE, help=f"{scales} (default {DEFAULT_SCALE})")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a PPO setting, e.g. num_updates=50")
    tr.add_argument("--device", default="cpu", help=DEVICE_HELP)
    tr.add_argument("--out", default="controller.pt", help="where to save the controller (default controller.pt)")
    tr.set_defaults(func=cmd_train)

    ru = sub.add_parser(
        "run",
        help="run co-design experiments: (task, algorithm, seed) jobs",
        description="Run every (task, algorithm, seed) job, in parallel with --jobs, under the "
        "scale's budget of env steps. Finished runs are skipped; --resume continues "
        "killed runs from their last checkpoint. Results go to "
        "RESULTS/<scale>/<task>/<algo>/seed-<n>/.",
    )
    ru.add_argument(
        "--algo",
        action="append",
        required=True,
        help="algorithm(s): see 'cuco-bench algorithms'; repeat or give a comma list",
    )
    ru.add_argument(
        "--task",
        action="append",
        required=True,
        help="task(s), or suite:NAME (suite:paper, suite:evogym): see 'cuco-bench tasks'",
    )
    ru.add_argument("--seeds", default="0", help="seeds: 3, 0-6 or 0,2,5 (default 0; at most 1,000 a command)")
    ru.add_argument(
        "--scale", default=DEFAULT_SCALE, help=f"{scales} (default {DEFAULT_SCALE}); budgets: cuco-bench scales"
    )
    ru.add_argument("--jobs", type=int, default=1, help="jobs run at once (default 1)")
    ru.add_argument(
        "--workers", type=int, default=None, help="processes per job for population training (default: cores / jobs)"
    )
    ru.add_argument(
        "--executor",
        default="local",
        help="local (process pool, default) or ray (connects to RAY_ADDRESS, or starts a local Ray)",
    )
    ru.add_argument("--device", default="cpu", help=DEVICE_HELP + " (a GPU run is seeded but not bit-reproducible)")
    ru.add_argument("--results", default="results", help="results directory (default ./results)")
    ru.add_argument("--resume", action="store_true", help="continue unfinished runs from their last checkpoint")
    ru.add_argument(
        "--restart",
        action="store_true",
        help="start unfinished runs over from step 0, deleting their progress and checkpoints "
        "(finished runs are still skipped)",
    )
    ru.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override an algorithm setting (of every --algo: each must have it); ALGO.KEY=VALUE: "
        "of that algorithm of the run only; 'cuco-bench algorithms NAME' lists the settings",
    )
    ru.add_argument(
        "--checkpoint-interval",
        type=float,
        default=30.0,
        help="seconds between checkpoints (default 30; 0: after every step)",
    )
    ru.add_argument(
        "--stop-after",
        type=int,
        default=0,
        metavar="STEPS",
        help="pause each run once it has done this many steps (CuCo: PPO iterations; population "
        "methods: generations), checkpointed and unfinished: a later --resume without it "
        "continues the same run (default 0: run to the end of the budget)",
    )
    ru.add_argument(
        "--drop-checkpoints",
        action="store_true",
        help="delete a run's checkpoints once it has finished (its config, progress rows, summary, "
        "best body and controller stay): for runs committed to a repository, as the campaign's "
        "queue runs them; by default a finished run keeps its last two (its final state, which "
        "an algorithm's own tools may read, e.g. examples/map_elites' figure)",
    )
    ru.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bars: a line per job when a unit of its work (a robot trained, an iteration) "
        "is done, at most every 30 s (cuco_bench.runner.PROGRESS_LINE_INTERVAL_S); the default "
        "when the output is not a terminal (a log, a pipe)",
    )
    ru.add_argument(
        "--log",
        default="",
        metavar="FILE",
        help="append one line per job step (env steps, scores, hours) to FILE, e.g. for background runs",
    )
    ru.add_argument(
        "--no-tensorboard",
        action="store_true",
        help="write no TensorBoard event file (default: one per run directory, if the tensorboard "
        "package is installed; see 'cuco-bench tensorboard')",
    )
    ru.set_defaults(func=cmd_run)

    qu = sub.add_parser(
        "queue",
        help="a queue of runs in a text file, kept going a few at a time (the campaign)",
        description=f"A queue file lists runs, one a line: {LINE_FORMAT} (scale default "
        "paper; results=SUBDIR: a folder under the queue's; order=file: a started run "
        "keeps its place in the file; KEY=VALUE: an algorithm "
        "setting; # comments). Its results go to the queue file's folder. 'run' keeps "
        "--slots of them going, each as its own 'cuco-bench run --resume'; 'status' "
        "shows where each stands and the core-hours left.",
    )
    qsub = qu.add_subparsers(dest="queue_command", metavar="ACTION")
    qsub.required = True
    qr = qsub.add_parser(
        "run",
        help="run the queue: --slots runs at once, started runs first, then file order",
        description="Keep --slots entries of QUEUE running, each as 'cuco-bench run ... --resume "
        "--jobs 1 --workers 1'. An entry is done when its run is finished, or with "
        "stop-after=N when its run has N steps; runs already started go first (unless "
        "their line says order=file), then the others in file order; two entries of one run never run at once. The "
        "file is read again whenever a slot is free, so edits take effect without a "
        "restart. A run that fails is logged and skipped until the next start. "
        "SIGTERM or Ctrl-C: nothing new starts; the runs save a checkpoint and stop. The log "
        "gives each run's core-hours at its end, and at the scheduler's end those of "
        "it and all its runs against the wall time since it started.",
    )
    qr.add_argument("queue", metavar="QUEUE", help="the queue file, e.g. campaign/queue")
    qr.add_argument("--slots", type=int, default=2, help="runs at once (default 2: one per core)")
    qr.add_argument(
        "--log", default="", metavar="FILE", help="append the scheduler's lines, and each run's line per step, to FILE"
    )
    qr.add_argument(
        "--poll",
        type=float,
        default=5.0,
        metavar="SECONDS",
        help="how often to look again for a run to start while a slot is free (default 5)",
    )
    qr.set_defaults(func=cmd_queue_run)
    qs = qsub.add_parser(
        "status",
        help="a row per entry: its state, progress and remaining core-hours",
        description="A row per entry of QUEUE in queue order: state (done, running, started, "
        "waiting, failed), steps, env steps of the budget, CuCo's stage, wall hours, "
        "and the core-hours left, at the median pace of the run's own last 20 progress "
        "rows (a row spanning a pause does not count as its pace; marked + when "
        "measured in a stage smaller than one still ahead of the run or its "
        "stop-after, as larger stages run slower: a lower bound; a run not started "
        "at its other seeds' core-hours, marked ~, where one of the same task, "
        "method, scale and settings has done what it asks); then the total, "
        "and the wall hours at --slots runs at once; and, while a scheduler runs, the CPU time "
        "it and its runs have used since it started, against the wall time.",
    )
    qs.add_argument("queue", metavar="QUEUE", help="the queue file, e.g. campaign/queue")
    qs.add_argument("--slots", type=int, default=2, help="runs at once, for the wall-time estimate (default 2)")
    qs.set_defaults(func=cmd_queue_status)

    sc = sub.add_parser(
        "scales",
        help="each scale's budget and the settings it changes",
        description="Each scale's budget of env steps per task (the same for every algorithm) "
        "and what it changes: CuCo's iterations per stage and rollout settings, the "
        "population methods' PPO updates per robot.",
    )
    sc.set_defaults(func=cmd_scales)

    al = sub.add_parser(
        "algorithms",
        help="list the registered co-design algorithms, or one's settings",
        description="Without NAME: one line per registered algorithm. With NAME (or "
        "--settings, for all of them): its settings, each with its type, its value "
        "at --scale, its valid values and its meaning. A run sets them with --set "
        "KEY=VALUE (every algorithm of the run must have KEY) or --set "
        "NAME.KEY=VALUE (that algorithm of the run only).",
    )
    al.add_argument("name", nargs="?", default="", metavar="NAME", help="an algorithm, e.g. cuco or ga+corrected")
    al.add_argument("--settings", action="store_true", help="every algorithm's settings")
    al.add_argument("--scale", default="small", help="the scale whose presets are shown (default small)")
    al.set_defaults(func=cmd_algorithms)

    tb = sub.add_parser(
        "tensorboard",
        help="open TensorBoard on a results folder (live runs' event files)",
        description="Run TensorBoard on RESULTS: every run below it that 'cuco-bench run' writes "
        "(or 'cuco-bench export-tb' exported) shows as one run, its progress.csv "
        "columns as scalars over env steps, a generation's robot scores as histograms.",
    )
    tb.add_argument("results", metavar="RESULTS", help="a results folder, a scale's folder or one run directory")
    tb.add_argument("--port", type=int, default=6006, help="TensorBoard's port (default 6006)")
    tb.add_argument(
        "--print", action="store_true", dest="print_only", help="print the command that opens it, and run nothing"
    )
    tb.set_defaults(func=cmd_tensorboard)

    ex = sub.add_parser(
        "export-tb",
        help="write TensorBoard event files from runs' progress.csv",
        description="Write the event file of every run at or under RUN_DIR from its progress.csv "
        "(the same file 'cuco-bench run' keeps live), into the run directory, or "
        "with --out into the same relative folder under OUT.",
    )
    ex.add_argument("run_dir", metavar="RUN_DIR", help="a run directory, or a folder of runs (e.g. campaign)")
    ex.add_argument("--out", help="write the event files under this folder instead of into the run directories")
    ex.set_defaults(func=cmd_export_tb)

    sh = sub.add_parser("show", help="a run's summary, a PNG of its best body and a GIF of it acting")
    sh.add_argument("run_dir", help="a run directory, e.g. results/small/walker/ga/seed-0")
    sh.add_argument("--out", help="where to write the PNG and GIF (default: the run directory)")
    sh.add_argument("--no-gif", action="store_true", help="skip the GIF (and the algorithm's own views)")
    sh.add_argument(
        "--attention-step",
        type=int,
        default=50,
        help="the step of the replay an algorithm's own view shows, e.g. CuCo's attention matrix (default 50)",
    )
    sh.set_defaults(func=cmd_show)
    return p


# ---- the handlers: each reads its arguments, calls the library, prints -------------------------------
def parse_sets(items) -> dict:
    """``--set KEY=VALUE`` items as a dict of strings (each setting's type is checked where it is used)."""
    out = {}
    for kv in items or []:
        if "=" not in kv:
            raise UserError(f"--set needs key=value, got {kv!r}")
        k, v = kv.split("=", 1)
        out[k.strip()] = v.strip()
    return out


MAX_SEEDS = 1000  # seeds one command plans at most (each one a run per task and algorithm)


def parse_seeds(text: str) -> list[int]:
    """``"0-6"``, ``"3"``, ``"0,2,5"`` or ``"0-2,7"`` -> a sorted list of distinct seeds; more than
    :data:`MAX_SEEDS` of them is a one-line ``UserError`` (a larger study splits its seeds over commands)."""
    ranges = []
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise UserError(f"bad --seeds {text!r}: use a seed (3), a range (0-6) or a list (0,2,5)")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if b < a:
            raise UserError(f"bad --seeds {text!r}: the range {part} runs backwards")
        ranges.append((a, b))
    total, end = 0, -1  # distinct seeds: the ranges merged
    for a, b in sorted(ranges):
        total += max(b - max(a, end + 1) + 1, 0)
        end = max(end, b)
    if total > MAX_SEEDS:
        raise UserError(
            f"--seeds {text!r} asks for {total:,} seeds; one command runs at most {MAX_SEEDS:,} "
            f"(e.g. --seeds 0-{MAX_SEEDS - 1}, then --seeds {MAX_SEEDS}-{2 * MAX_SEEDS - 1})"
        )
    return sorted({s for a, b in ranges for s in range(a, b + 1)})


def _split(values) -> list[str]:
    return [x.strip() for v in values for x in v.split(",") if x.strip()]


def cmd_bench(args) -> int:
    from .bench import format_record, run_bench

    if not args.seconds > 0:  # (also NaN)
        raise UserError(f"--seconds must be a time per case > 0, got {args.seconds}")
    if args.updates is not None and args.updates < 1:
        raise UserError(f"--updates must be at least 1, got {args.updates}")
    for r in run_bench(
        args.what, seconds=args.seconds, cases=args.case, profile=args.profile, updates=args.updates, device=args.device
    ):
        if args.json:
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items()}), flush=True)
        else:
            print(format_record(r), flush=True)
    return 0


def cmd_tasks(args) -> int:
    from .envs import task_rows

    errors: list = []
    rows = task_rows(
        errors, speed_steps=0 if args.no_speed else 100
    )  # a task that cannot be built: its own error line, the others listed
    for e in errors:
        print(f"cuco-bench: error: {e}", file=sys.stderr)
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 1 if errors else 0
    if not rows:
        return 1
    head = list(rows[0])
    width = {h: max(len(h), *(len(str(r[h])) for r in rows)) for h in head}
    print("  ".join(h.ljust(width[h]) for h in head))
    for r in rows:
        print("  ".join(str(r[h]).ljust(width[h]) for h in head))
    print("N = number of robot points; modular view: one 9-number token per design-grid cell, plus the task obs")
    print("suites: --task suite:NAME runs them all; steps_per_s: the body W5 alone, one env, zero action")
    return 1 if errors else 0


def cmd_rollout(args) -> int:
    import numpy as np

    from .bodies import check_task_body, load_body
    from .registry import resolve_task
    from .rl.controller import load_any_controller
    from .rollout import check_controller_task, controller_actions, controller_body, load_actions, rollout

    task = resolve_task(args.task)  # an unknown task is the first error to report
    if (args.actions is None) == (args.controller is None):
        raise UserError("give exactly one of --actions ACTIONS.npy or --controller CONTROLLER.pt")
    if args.gif:
        check_output_file(args.gif, "--gif")  # before any work
    if args.controller is not None:
        controller = load_any_controller(args.controller)
        if getattr(controller, "obs_view", "flat") != "flat":
            raise UserError(
                f"controller file {str(args.controller)!r} is a CuCo policy; rollout --controller "
                "replays the controllers 'cuco-bench train' saves (use 'cuco-bench show' on its run)"
            )
        check_controller_task(task, controller, args.controller)
        body = load_body(args.body) if args.body else controller_body(controller, args.controller)
        check_task_body(task, body)
        try:
            actions = controller_actions(args.task, body, controller, args.controller)
        except (RuntimeError, IndexError) as exc:  # the network does not fit this body or task
            raise UserError(
                f"controller file {str(args.controller)!r} does not fit this body and task "
                f"({exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                "it was trained for its own body (--body left out) and task"
            ) from None
    else:
        if not args.body:
            raise UserError("--body is required with --actions")
        body = load_body(args.body)
        check_task_body(task, body)
        actions = load_actions(args.actions)
    out = rollout(args.task, body, actions, gif=args.gif)
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{out['task']}: total reward {out['total_reward']:.4f} over {out['steps']} steps "
            f"(terminated {out['terminated']}, truncated {out['truncated']}); final robot COM "
            f"{np.round(out['robot_com'][-1], 4).tolist() if out['robot_com'] else None}"
        )
    if args.gif:
        print(f"wrote {out['gif']}", file=sys.stderr if args.json else sys.stdout)
    return 0


def cmd_train(args) -> int:
    from tqdm import tqdm

    from .bodies import check_task_body, load_body
    from .registry import resolve_task
    from .rl.controller import controller_config, save_controller, train_controller
    from .rl.device import resolve_device

    task = resolve_task(args.task)
    body = load_body(args.body)
    check_task_body(task, body)
    out_path = check_output_file(args.out, "--out")  # before the training, not after it
    if not out_path.parent.is_dir():  # (a typo in a folder's name must not grow a tree of folders)
        raise UserError(
            f"--out {str(args.out)!r}: the folder {str(out_path.parent)!r} does not exist; "
            "create it first, or give a file in an existing folder"
        )
    from .atomic import check_writable

    check_writable(out_path)  # a full disk fails now, not after the training
    cfg = controller_config(args.scale, **parse_sets(args.set))
    device = resolve_device(args.device)
    bar = tqdm(
        total=cfg.num_updates * cfg.batch_size,
        unit="step",
        unit_scale=True,
        desc=f"{task.world} seed {args.seed}",
        disable=not sys.stderr.isatty(),
    )
    best = []

    def progress(rec):
        best.append(rec["eval_return"])
        if bar.disable:  # a log or a pipe: a plain line per evaluation
            print(
                f"{task.world} seed {args.seed}: {rec['env_steps']:,}/{bar.total:,} env steps, evaluation "
                f"{rec['eval_return']:.3f}, best {max(best):.3f}",
                file=sys.stderr,
                flush=True,
            )
            return
        bar.n = rec["env_steps"]
        bar.set_postfix(eval=f"{rec['eval_return']:.3f}", best=f"{max(best):.3f}")
        bar.refresh()

    res = train_controller(task, body, cfg, seed=args.seed, progress=progress, device=device)
    bar.close()
    save_controller(res, out_path)
    print(
        json.dumps(
            {
                "task": res.task,
                "fitness": res.fitness,
                "best_update": res.best_update,
                "env_steps": res.env_steps,
                "wall_time": round(res.wall_time, 2),
                "controller": str(args.out),
            }
        )
    )
    return 0


def run_options(args):
    """``cuco-bench run``'s options (all but --algo, --task, --seeds and --jobs), as one object."""
    from .batch import default_workers  # (import cost, as every command's imports: see the module's docstring)
    from .jobs import RunOptions

    return RunOptions(
        scale=args.scale,
        results=args.results,
        overrides=parse_sets(args.set),
        resume=args.resume,
        workers=args.workers if args.workers is not None else default_workers(args.jobs),
        checkpoint_interval=args.checkpoint_interval,
        executor=args.executor,
        log=args.log,
        device=args.device,
        stop_after=args.stop_after,
        restart=args.restart,
        tensorboard=not args.no_tensorboard,
        drop_checkpoints=args.drop_checkpoints,
    )


def cmd_run(args) -> int:
    from pathlib import Path

    from .batch import run_jobs
    from .jobs import job_config, plan_jobs

    if args.executor not in ("local", "ray"):
        raise UserError(f"unknown executor {args.executor!r}; valid executors: local, ray")
    if args.jobs < 1:
        raise UserError(f"--jobs must be at least 1, got {args.jobs}")
    if args.executor == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise UserError("--executor ray needs Ray: pip install 'cuco-bench[ray]'") from None
    jobs = plan_jobs(_split(args.algo), _split(args.task), parse_seeds(args.seeds), run_options(args))
    budgets = sorted({(job_config(j)["budget"], j.task) for j in jobs})
    per_task = ", ".join(f"{t} {b:,}" for b, t in budgets[:3]) + (", ..." if len(budgets) > 3 else "")
    print(
        f"cuco-bench run: {len(jobs)} job(s) at scale {args.scale!r} (budget in env steps per run: {per_task}); "
        f"results under {Path(args.results) / args.scale}/",
        flush=True,
    )
    bad = 0
    for o in run_jobs(
        jobs, n_parallel=args.jobs, executor=args.executor, progress=not args.no_progress and sys.stderr.isatty()
    ):
        if o.traceback:  # a bug, not a mistake of the user's: its traceback, then the line naming the run
            print(o.traceback.rstrip(), file=sys.stderr, flush=True)
        print(o.line(), flush=True)
        bad += not o.ok
    return 1 if bad else 0


def _need_tensorboard(what: str) -> None:
    from .tensorboard import available

    if not available():
        raise UserError(f"{what} needs the tensorboard package: pip install tensorboard")


def cmd_tensorboard(args) -> int:
    import os
    import shlex
    from pathlib import Path

    from .tensorboard import EVENT_FILE

    root = Path(args.results)
    if not root.is_dir():
        raise UserError(f"no results folder {args.results!r}")
    found = sum(1 for _ in root.rglob(EVENT_FILE))
    cmd = [sys.executable, "-m", "tensorboard.main", "--logdir", str(root), "--port", str(args.port)]
    print(
        f"{found} run(s) with an event file under {root}"
        + ("" if found else f"; write them from progress.csv with: cuco-bench export-tb {shlex.quote(str(root))}")
    )
    print("TensorBoard: " + shlex.join(cmd) + f"   (then open http://localhost:{args.port})", flush=True)
    if args.print_only:
        return 0
    _need_tensorboard("cuco-bench tensorboard")
    os.execv(cmd[0], cmd)  # TensorBoard takes over the process (Ctrl-C stops it)


def cmd_export_tb(args) -> int:
    _need_tensorboard("cuco-bench export-tb")
    from .tensorboard import export

    paths = export(args.run_dir, out=args.out)
    for p in paths:
        print(f"wrote {p}")
    print(f"{len(paths)} event file(s)")
    return 0


def cmd_queue_run(args) -> int:
    from .queue.scheduler import Scheduler

    return Scheduler(args.queue, slots=args.slots, log=args.log, poll=args.poll).run()


def cmd_queue_status(args) -> int:
    from .queue.status import status_table

    if args.slots < 1:
        raise UserError(f"--slots must be at least 1, got {args.slots}")
    print(status_table(args.queue, slots=args.slots))
    return 0


def cmd_scales(args) -> int:
    from .registry import resolve_algorithm, resolve_task, task_names
    from .rl.controller import ControllerConfig
    from .scales import ITERATION_STEPS, SCALES, budget, settings

    cuco = resolve_algorithm("cuco").Config  # CuCo's own preset changes, read through the registry
    paper = cuco.preset("paper")
    by_stages = {}
    for t in task_names():
        by_stages.setdefault(len(resolve_task(t).curriculum), []).append(t)
    for scale in SCALES:
        s = settings(scale)
        changed = {k: v for k, v in cuco.preset(scale).to_dict().items() if v != getattr(paper, k)}
        ppo = ControllerConfig.preset(scale)
        cfg = cuco.preset(scale)  # the budget is counted in Table 2's iterations; a scale's may be smaller
        per_iteration = cfg.num_envs * cfg.num_steps
        iterations = -(-s.iterations_per_stage * ITERATION_STEPS // per_iteration)
        unit = (
            ""
            if per_iteration == ITERATION_STEPS
            else f" (the budget of {s.iterations_per_stage:,} of Table 2's {ITERATION_STEPS:,})"
        )
        print(
            f"{scale}: {iterations:,} CuCo iterations of {per_iteration:,} steps per curriculum stage{unit}, "
            f"evaluated every {s.cuco_eval_interval}"
        )
        for n, tasks in sorted(by_stages.items(), reverse=True):
            print(f"  budget {budget(tasks[0], scale):>12,} env steps  ({n} stages: {', '.join(tasks)})")
        print(f"  CuCo settings: {changed or 'Table 2 as in the paper'}")
        print(
            f"  GA / CPPN-NEAT / BO / random search and cuco-bench train: {ppo.num_updates} PPO updates of "
            f"{ppo.num_envs} x {ppo.num_steps} steps per robot ({ppo.num_updates * ppo.num_envs * ppo.num_steps:,} "
            f"steps), evaluated every {ppo.eval_interval}{' and after the last' if ppo.final_eval else ''}"
        )
    return 0


def cmd_algorithms(args) -> int:
    from .registry import algorithm_name, algorithm_names, algorithm_specs, describe_algorithm, resolve_algorithm
    from .scales import check_scale

    check_scale(args.scale)
    names = [algorithm_name(args.name)] if args.name else algorithm_names()
    for name in names:
        cls = resolve_algorithm(name)
        base = name.partition("+")[0]
        variants = ", ".join(f"{base}+{v}" for v in getattr(cls, "variants", {}) or {})
        print(
            f"{name:<16} {describe_algorithm(cls, name)}  [{algorithm_specs()[base]}]"
            + (f" (variants: {variants})" if variants and "+" not in name else "")
        )
        if args.name or args.settings:
            print_settings(cls.Config, args.scale)
    return 0


def print_settings(config_cls, scale: str) -> None:
    """A table of a config's settings: name, type, value at ``scale``, valid values, meaning."""
    from .settings import describe_settings

    rows = describe_settings(config_cls, scale)
    head = {"name": "setting", "type": "type", "default": f"{scale}", "valid": "valid", "meaning": "meaning"}
    cells = [{k: str(r[k]) for k in head} for r in rows]
    width = {k: max(len(head[k]), *(len(c[k]) for c in cells)) for k in head if k != "meaning"}

    def line(c):
        return "  " + "  ".join(c[k].ljust(width[k]) for k in width) + "  " + c["meaning"]

    print(line(head).rstrip())
    for c in cells:
        print(line(c).rstrip())


def cmd_show(args) -> int:
    from pathlib import Path

    from .bodies import load_body
    from .registry import resolve_task
    from .rl.controller import load_any_controller
    from .rollout import replay_gif
    from .sim.render import body_image, save_png
    from .store import CONFIG_FORMAT, CONFIG_KEYS, SUMMARY_FORMAT, SUMMARY_NUMBERS, RunDir, check_numbers, read_json

    if args.attention_step < 0:
        raise UserError(f"--attention-step must be a step of the replay, 0 or more, got {args.attention_step}")
    rd = RunDir(args.run_dir)
    if rd.path.exists() and not rd.path.is_dir():
        raise UserError(f"{args.run_dir} is a file, not a run directory (a folder holding config.json)")
    if not rd.path.is_dir():
        raise UserError(f"{args.run_dir} is not a run directory (no such folder)")
    if not rd.config_path.exists():
        raise UserError(f"{args.run_dir} is not a run directory (no config.json)")
    out_dir = Path(args.out or rd.path)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {str(out_dir)!r} is a file; give a folder for the PNG and GIF")
    cfg = read_json(rd.config_path, "run config", CONFIG_KEYS, reads=CONFIG_FORMAT)
    try:
        print(
            f"run {rd.path}: {cfg['algo']} on {cfg['task']}, seed {cfg['seed']}, scale {cfg['scale']}, "
            f"budget {int(cfg['budget']):,} env steps"
        )
    except (TypeError, ValueError):
        raise UserError(
            f"run config {str(rd.config_path)!r} is damaged: budget {cfg['budget']!r} is not a number"
        ) from None
    if not rd.summary_path.exists():
        prog = rd.read_progress()
        print(
            f"unfinished: {len(prog)} steps logged"
            + (
                f", {int(float(prog[-1]['env_steps'])):,} env steps, best score {prog[-1].get('best_score')}"
                if prog
                else ""
            )
        )
        return 0
    s = read_json(
        rd.summary_path,
        "run summary",
        ("final_score", "test_returns", "env_steps", "overshoot", "units", "wall_time"),
        reads=SUMMARY_FORMAT,
    )
    check_numbers(s, SUMMARY_NUMBERS, f"run summary {str(rd.summary_path)!r}")
    try:
        print(
            f"final score {float(s['final_score']):.4f} (mean of {len(s['test_returns'])} deterministic test "
            f"episodes); {int(s['env_steps']):,} env steps (overshoot {int(s['overshoot']):,}), {s['units']} "
            f"units of work, {float(s['wall_time']):.0f} s"
        )
    except (TypeError, ValueError):
        raise UserError(f"run summary {str(rd.summary_path)!r} is damaged: a value has the wrong type") from None
    if s.get("best_body") is None:
        print("no valid body was found in this run (final score 0)")
        return 0
    body = load_body(rd.path / "best_body.json")
    print("best body (row 0 = top; 0 empty, 1 rigid, 2 soft, 3 H actuator, 4 V actuator):")
    for row in body:
        print("  " + " ".join(str(v) for v in row))
    try:
        has_box = bool(resolve_task(cfg["task"]).moving_objects())
    except UserError:  # a task this installation does not have: its picture without a box
        has_box = False
    png = save_png(body_image(body, legend=True, box=has_box), out_dir / "best_body.png")
    print(f"wrote {png}")
    if not args.no_gif:
        controller = load_any_controller(rd.path / "best_controller.pt")
        gif = out_dir / "best.gif"
        total, steps = replay_gif(cfg["task"], body, controller, gif)
        print(f"wrote {gif} (replay: reward {total:.4f} over {steps} steps)")
        views = getattr(controller, "views", None)  # an algorithm's own views of its controller (CuCo: attention)
        if views and args.attention_step > steps:
            raise UserError(
                f"--attention-step {args.attention_step} is past the replay's end: it has {steps} steps; "
                f"give 0 to {steps}"
            )
        for path, what in views(cfg["task"], body, out_dir, step=args.attention_step) if views else []:
            print(f"wrote {path} ({what})")
    return 0


def main(argv=None) -> int:
    import signal

    from .executors import Stopped, catch_stops_in_callbacks, stop_on_signal

    args = build_parser().parse_args(argv)
    # SIGTERM (timeout, schedulers) stops a command as Ctrl-C does: workers stopped, locks released
    previous = signal.signal(signal.SIGTERM, stop_on_signal)
    catch_stops_in_callbacks()
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # the output went to a pipe that closed early (| head): not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 0
    except UserError as exc:  # bad input: one line naming the value and what would be valid
        print(f"cuco-bench: error: {exc}", file=sys.stderr)
        return 2
    # any other exception, a plain ValueError too, is a bug of cuco-bench or of a plugin: its traceback
    except (KeyboardInterrupt, Stopped):
        hint = (
            " (unfinished runs continue from their last checkpoint with the same command and --resume)"
            if args.command == "run"
            else ""
        )
        print(f"cuco-bench: stopped{hint}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
