"""The ``run``, ``algorithms`` and ``show`` commands."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def parse_sets(items) -> dict:
    out = {}
    for kv in items or []:
        if "=" not in kv:
            raise ValueError(f"--set needs key=value, got {kv!r}")
        k, v = kv.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _split(values) -> list[str]:
    return [x.strip() for v in values for x in v.split(",") if x.strip()]


def main_run(args) -> int:
    from .runner import default_workers, parse_seeds, plan_jobs, run_jobs

    if args.executor not in ("local", "ray"):
        raise ValueError(f"unknown executor {args.executor!r}; valid executors: local, ray")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {args.jobs}")
    if args.executor == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("--executor ray needs Ray: pip install 'cuco-bench[ray]'") from None
    seeds = parse_seeds(args.seeds)
    workers = args.workers if args.workers is not None else default_workers(args.jobs)
    jobs = plan_jobs(_split(args.algo), _split(args.task), seeds, args.scale, args.results,
                     overrides=parse_sets(args.set), resume=args.resume, workers=workers,
                     checkpoint_interval=args.checkpoint_interval, executor=args.executor,
                     log=getattr(args, "log", "") or "", device=getattr(args, "device", "cpu"))
    from .scales import budget
    budgets = sorted({(budget(j.task, j.scale), j.task) for j in jobs})
    per_task = ", ".join(f"{t} {b:,}" for b, t in budgets[:3]) + (", ..." if len(budgets) > 3 else "")
    print(f"cuco-bench run: {len(jobs)} job(s) at scale {args.scale!r} (budget in env steps per run: {per_task}); "
          f"results under {Path(args.results) / args.scale}/", flush=True)
    outcomes = run_jobs(jobs, n_parallel=args.jobs, executor=args.executor, progress=not args.no_progress)
    bad = 0
    for o in outcomes:
        line = f"{o['job']}: {o['status']}"
        if "final_score" in o:
            line += f", final score {o['final_score']:.4f}"
        if "message" in o:
            line += f": {o['message']}"
        print(line, flush=True)
        bad += o["status"] not in ("finished", "skipped (finished)")
    return 1 if bad else 0


def main_scales(args) -> int:
    from .registry import resolve_algorithm, task_names, resolve_task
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
        print(f"{scale}: {s.iterations_per_stage} CuCo iterations of {ITERATION_STEPS} steps per curriculum stage, "
              f"evaluated every {s.cuco_eval_interval}")
        for n, tasks in sorted(by_stages.items(), reverse=True):
            print(f"  budget {budget(tasks[0], scale):>12,} env steps  ({n} stages: {', '.join(tasks)})")
        print(f"  CuCo settings: {changed or 'Table 2 as in the paper'}")
        print(f"  GA / CPPN-NEAT / BO / random search and cuco-bench train: {ppo.num_updates} PPO updates of "
              f"{ppo.num_envs} x {ppo.num_steps} steps per robot ({ppo.num_updates * ppo.num_envs * ppo.num_steps:,} "
              f"steps), evaluated every {ppo.eval_interval}{' and after the last' if ppo.final_eval else ''}")
    return 0


def main_algorithms(args) -> int:
    from .registry import algorithm_names, algorithm_specs, resolve_algorithm

    for name in algorithm_names():
        print(f"{name:<16} {algorithm_line(resolve_algorithm(name), name)}  [{algorithm_specs()[name]}]")
    return 0


def algorithm_line(cls, name: str = "") -> str:
    """One line describing an algorithm class: the first paragraph of its own docstring (else its
    module's), without a leading "<name>:" and without references to sections of design notes."""
    import re
    doc = (cls.__dict__.get("__doc__") or sys.modules[cls.__module__].__doc__ or "").strip()
    line = " ".join(doc.split("\n\n")[0].split())  # the first paragraph, on one line
    line = re.sub(r"\s*\((?:see\s+)?DESIGN\s*§\s*[\d.]+\)", "", line)
    line = re.sub(r"[,;]?\s*(?:see\s+)?DESIGN\s*§\s*[\d.]+", "", line)
    if name and line.lower().startswith(f"{name.lower()}:"):
        line = line[len(name) + 1:]
    return line.strip()


def main_show(args) -> int:
    from .bodies import load_body
    from .sim.render import body_image, save_png
    from .store import CONFIG_KEYS, RunDir, read_json

    rd = RunDir(args.run_dir)
    if not rd.path.is_dir():
        raise ValueError(f"{args.run_dir} is not a run directory (no such folder)")
    if not rd.config_path.exists():
        raise ValueError(f"{args.run_dir} is not a run directory (no config.json)")
    out_dir = Path(args.out or rd.path)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"--out {str(out_dir)!r} is a file; give a folder for the PNG and GIF")
    cfg = read_json(rd.config_path, "run config", CONFIG_KEYS)
    try:
        print(f"run {rd.path}: {cfg['algo']} on {cfg['task']}, seed {cfg['seed']}, scale {cfg['scale']}, "
              f"budget {int(cfg['budget']):,} env steps")
    except (TypeError, ValueError):
        raise ValueError(f"run config {str(rd.config_path)!r} is damaged: budget {cfg['budget']!r} is not a number") from None
    if not rd.summary_path.exists():
        prog = rd.read_progress()
        print(f"unfinished: {len(prog)} steps logged" + (f", {int(float(prog[-1]['env_steps'])):,} env steps, "
                                                         f"best score {prog[-1].get('best_score')}" if prog else ""))
        return 0
    s = read_json(rd.summary_path, "run summary",
                  ("final_score", "test_returns", "env_steps", "overshoot", "units", "wall_time"))
    try:
        print(f"final score {float(s['final_score']):.4f} (mean of {len(s['test_returns'])} deterministic test "
              f"episodes); {int(s['env_steps']):,} env steps (overshoot {int(s['overshoot']):,}), {s['units']} "
              f"units of work, {float(s['wall_time']):.0f} s")
    except (TypeError, ValueError):
        raise ValueError(f"run summary {str(rd.summary_path)!r} is damaged: a value has the wrong type") from None
    if s.get("best_body") is None:
        print("no valid body was found in this run (final score 0)")
        return 0
    body = load_body(rd.path / "best_body.json")
    print("best body (row 0 = top; 0 empty, 1 rigid, 2 soft, 3 H actuator, 4 V actuator):")
    for row in body:
        print("  " + " ".join(str(v) for v in row))
    png = save_png(body_image(body, legend=True, box=_has_box(cfg["task"])), out_dir / "best_body.png")
    print(f"wrote {png}")
    if not args.no_gif:
        controller = load_any_controller(rd.path / "best_controller.pt")
        gif = out_dir / "best.gif"
        total, steps = replay_gif(cfg["task"], body, controller, gif)
        print(f"wrote {gif} (replay: reward {total:.4f} over {steps} steps)")
        if getattr(controller, "obs_view", "flat") == "modular" and controller.policy.actor.attention:
            png = attention_png(cfg["task"], body, controller, args.attention_step,
                                out_dir / f"attention-step{args.attention_step}.png")
            print(f"wrote {png} (the control policy's attention at step {args.attention_step})")
    return 0


def _has_box(task) -> bool:
    from .registry import resolve_task
    try:
        return bool(resolve_task(task).has_box)
    except ValueError:
        return False


def attention_png(task, body, controller, step: int, path):
    """A heatmap of the control policy's attention (paper Appendix C) at ``step`` of a replay."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch

    from .envs import TaskBatch
    from .registry import resolve_task
    batch = TaskBatch(resolve_task(task), [body], obs_view="modular", design_shape=controller.design_shape)
    obs = batch.observations()
    for _ in range(step):
        obs, _, term, trunc, _ = batch.step(controller(obs))
        if term[0] or trunc[0]:
            break
    n, G = obs["tokens"].shape[:2]
    full = {"phase": np.zeros((n, 1), np.float32), "design": np.zeros((n, G, 9), np.float32), **obs,
            "act_mask": np.zeros((n, G), np.int8)}
    x = controller.norm(full, update=False)
    with torch.no_grad():
        w = controller.policy.actor.attention_weights(torch.as_tensor(x["tokens"]),
                                                      torch.as_tensor(x["mask"]).bool())[0].numpy()
    cells = np.flatnonzero(obs["mask"][0] == 0)
    names = {1: "R", 2: "S", 3: "H", 4: "V"}
    size = controller.design_shape[1]
    labels = [f"({c // size},{c % size}){names.get(int(np.asarray(body).reshape(-1)[c]), '?')}" for c in cells]
    fig, ax = plt.subplots(figsize=(0.35 * len(cells) + 2, 0.35 * len(cells) + 1.5))
    im = ax.imshow(w[np.ix_(cells, cells)], cmap="viridis")
    ax.set_xticks(range(len(cells)), labels, rotation=90, fontsize=7)
    ax.set_yticks(range(len(cells)), labels, fontsize=7)
    ax.set_xlabel("key voxel (row, col) material")
    ax.set_ylabel("query voxel")
    ax.set_title(f"attention at step {step}")
    fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
    return path


def load_any_controller(path):
    """A saved controller of any kind: an MLP of the baselines, or one a plugin saved (CuCo's policy),
    loaded by the ``Controller`` class of the registered algorithm whose ``Controller.FORMAT`` is the
    file's format tag.

    The file is read with ``torch.load(..., weights_only=True)`` (tensors and plain containers only, so a
    crafted file cannot run code) and its format tag checked before anything else; a file that is not
    a cuco-bench controller gives a one-line ``ValueError`` naming it."""
    from .rl.controller import CONTROLLER_FORMAT, controller_from_data, read_torch_file
    data = read_torch_file(path)
    fmt = data.get("format") if isinstance(data, dict) else None
    if fmt == CONTROLLER_FORMAT:
        return controller_from_data(data, path)
    from .registry import algorithm_names, resolve_algorithm
    for name in algorithm_names():  # a plugin's saved controllers: its Controller class, by format tag
        loader = getattr(resolve_algorithm(name), "Controller", None)
        if loader is None or getattr(loader, "FORMAT", None) != fmt:
            continue
        try:
            return loader.load(path)
        except ValueError:
            raise
        except Exception as exc:  # the right tag, a damaged spec
            raise ValueError(f"controller file {str(path)!r} is damaged ({exc.__class__.__name__}: "
                             f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    raise ValueError(f"{str(path)!r} is not a controller file cuco-bench knows")


def replay_gif(task, body, controller, path, every: int = 2):
    """One deterministic episode of ``controller`` on ``body``, written as a GIF; (return, steps)."""
    from .envs import play_episode
    from .sim.render import render_frame, save_gif
    frames = []

    def record(batch, action, done):
        if batch.t[0] % every == 0 or done:
            frames.append(render_frame(batch.sim, 0))

    total, steps = play_episode(task, body, controller, on_step=record)
    save_gif(frames, path)
    return total, steps
