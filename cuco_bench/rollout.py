"""``cuco-bench rollout``: replay an action sequence on a body in a task, print what happened."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .bodies import load_body
from .envs import TaskBatch
from .registry import resolve_task


def rollout(task, body, actions, gif=None, gif_every: int = 2) -> dict:
    """Run ``actions`` (steps x actuators, env units in [-1, 1]) from the task's start.

    Stops at the end of the actions, at termination or at the time limit, whichever comes first.
    """
    cls = resolve_task(task)
    batch = TaskBatch(cls, [body])
    actions = np.asarray(actions, dtype=np.float64)
    n_act = batch.single_action_space.shape[0]
    if actions.ndim == 1 and n_act == 1:
        actions = actions[:, None]
    if actions.ndim != 2 or actions.shape[1] != n_act:
        raise ValueError(f"actions must have shape (steps, {n_act}) for this body ({n_act} actuators), "
                         f"got {actions.shape}")
    frames, coms, box = [], [], []
    total, term, trunc, steps = 0.0, False, False, 0
    if gif:
        from .sim.render import render_frame
        frames.append(render_frame(batch.sim, 0))
    for k, a in enumerate(actions):
        _, r, te, tr, _ = batch.step(a[None])
        total += float(r[0])
        steps += 1
        coms.append(batch.state.com[0].tolist())
        if cls.has_box:
            box.append(batch.state.box_com[0].tolist())
        if gif and (k % gif_every == 0 or te[0] or tr[0]):
            frames.append(render_frame(batch.sim, 0))
        term, trunc = bool(te[0]), bool(tr[0])
        if term or trunc:
            break
    out = {"task": cls.world, "total_reward": total, "steps": steps, "terminated": term, "truncated": trunc,
           "robot_com": coms}
    if cls.has_box:
        out["object_com"] = box
    if gif:
        from .sim.render import save_gif
        save_gif(frames, gif, fps=30)
        out["gif"] = str(gif)
    return out


def controller_actions(task, body, controller) -> np.ndarray:
    """The actions a (flat-view) controller takes in one deterministic episode."""
    from .envs import play_episode
    acts = []
    play_episode(task, body, controller, on_step=lambda batch, a, done: acts.append(np.asarray(a)[0]))
    return np.array(acts, dtype=np.float64)


def main_rollout(args) -> int:
    resolve_task(args.task)  # an unknown task is the first error to report
    if (args.actions is None) == (args.controller is None):
        raise ValueError("give exactly one of --actions ACTIONS.npy or --controller CONTROLLER.pt")
    if args.gif:
        from .sim.render import check_output_file
        check_output_file(args.gif, "--gif")  # before any work
    if args.controller is not None:
        from .commands import load_any_controller
        controller = load_any_controller(args.controller)
        if getattr(controller, "obs_view", "flat") != "flat":
            raise ValueError(f"controller file {str(args.controller)!r} is a CuCo policy; rollout --controller "
                             "replays the controllers 'cuco-bench train' saves (use 'cuco-bench show' on its run)")
        body = load_body(args.body) if args.body else _controller_body(controller, args.controller)
        try:
            actions = controller_actions(args.task, body, controller)
        except (RuntimeError, IndexError) as exc:  # the network does not fit this body or task
            raise ValueError(f"controller file {str(args.controller)!r} does not fit this body and task "
                             f"({exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                             "it was trained for its own body (--body left out) and task") from None
    else:
        if not args.body:
            raise ValueError("--body is required with --actions")
        body = load_body(args.body)
        actions = load_actions(args.actions)
    out = rollout(args.task, body, actions, gif=args.gif)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{out['task']}: total reward {out['total_reward']:.4f} over {out['steps']} steps "
              f"(terminated {out['terminated']}, truncated {out['truncated']}); final robot COM "
              f"{np.round(out['robot_com'][-1], 4).tolist() if out['robot_com'] else None}")
    if args.gif:
        print(f"wrote {out['gif']}", file=sys.stderr if args.json else sys.stdout)
    return 0


def load_actions(path) -> np.ndarray:
    """An actions ``.npy``; any problem is a one-line ``ValueError`` naming the file."""
    path = Path(path)
    name = f"actions file {str(path)!r}"
    if not path.exists():
        raise ValueError(f"{name} does not exist")
    if path.is_dir():
        raise ValueError(f"{name} is a directory; give a .npy of shape (steps, actuators)")
    try:
        actions = np.load(path, allow_pickle=False)
    except OSError as exc:
        raise ValueError(f"{name} could not be read: {exc.strerror or exc}") from None
    except (ValueError, EOFError) as exc:
        raise ValueError(f"{name} is not a .npy array file ({str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__})") from None
    if not isinstance(actions, np.ndarray) or not np.issubdtype(actions.dtype, np.number):
        raise ValueError(f"{name} does not hold a numeric array")
    return actions


def _controller_body(controller, path) -> np.ndarray:
    body = getattr(controller, "data", {}).get("body")
    if body is None:
        raise ValueError(f"controller file {str(path)!r} holds no body; give one with --body")
    try:
        from .sim.body import as_body_array
        return as_body_array(np.asarray(body))
    except (ValueError, TypeError) as exc:
        raise ValueError(f"controller file {str(path)!r} holds an invalid body ({exc})") from None


def main_tasks(args) -> int:
    from .registry import task_names

    w5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]
    rows = []
    for name in task_names():
        cls = resolve_task(name)
        batch = TaskBatch(cls, [w5], obs_view="flat")
        k = batch.single_observation_space.shape[0] - 2 * int(batch.n_pts[0])
        rows.append({"task": name, "id": f"cuco_bench/{cls.world}",
                     "design_space": "x".join(map(str, cls.design_space)),
                     "curriculum": " -> ".join(f"{s[0]}x{s[1]}" for s in cls.curriculum),
                     "steps": cls.max_steps, "flat_obs": f"2N+{k}", "flat_obs_W5": 2 * int(batch.n_pts[0]) + k,
                     "modular_task_obs": k})
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    head = ["task", "id", "design_space", "curriculum", "steps", "flat_obs", "flat_obs_W5", "modular_task_obs"]
    width = {h: max(len(h), *(len(str(r[h])) for r in rows)) for h in head}
    print("  ".join(h.ljust(width[h]) for h in head))
    for r in rows:
        print("  ".join(str(r[h]).ljust(width[h]) for h in head))
    print("N = number of robot points; modular view: one 9-number token per design-grid cell, plus the task obs")
    return 0


def main_train(args) -> int:
    """``cuco-bench train``: train one body's controller with PPO and save it."""
    from tqdm import tqdm

    from .rl.controller import controller_config, save_controller, train_controller

    from .sim.render import check_output_file

    task = resolve_task(args.task)
    body = load_body(args.body)
    out_path = check_output_file(args.out, "--out")  # before the training, not after it
    from .commands import parse_sets
    overrides = parse_sets(args.set)
    cfg = controller_config(args.scale, **overrides)
    from .rl.device import resolve_device
    device = resolve_device(args.device)
    bar = tqdm(total=cfg.num_updates * cfg.batch_size, unit="step", unit_scale=True, desc=f"{task.world} seed {args.seed}")

    def progress(rec):
        bar.n = rec["env_steps"]
        bar.set_postfix(eval=f"{rec['eval_return']:.3f}", best=f"{max(best.append(rec['eval_return']) or best):.3f}")
        bar.refresh()

    best: list = []
    res = train_controller(task, body, cfg, seed=args.seed, progress=progress, device=device)
    bar.close()
    tmp = out_path.with_name(out_path.name + ".tmp")
    try:
        save_controller(res, out_path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        from .store import write_error
        raise write_error(out_path, exc) from None
    print(json.dumps({"task": res.task, "fitness": res.fitness, "best_update": res.best_update,
                      "env_steps": res.env_steps, "wall_time": round(res.wall_time, 2), "controller": str(args.out)}))
    return 0

