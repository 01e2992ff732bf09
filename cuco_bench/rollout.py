"""Replays: an action sequence on a body (``cuco-bench rollout``), a controller's deterministic episode
as actions or as a GIF (``cuco-bench show``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .envs import TaskBatch, play_episode
from .errors import UserError
from .registry import resolve_task
from .sim.body import as_body_array
from .sim.render import render_frame, save_gif
from .store import is_npy_file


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
        raise UserError(
            f"actions must have shape (steps, {n_act}) for this body ({n_act} actuators), got {actions.shape}"
        )
    if not np.isfinite(actions).all():  # the env refuses them too, but as a bug of the code that stepped it
        k = int(np.flatnonzero(~np.isfinite(actions).all(axis=1))[0])
        raise UserError(
            f"{cls.__name__}: actions must be finite, got {actions[k][~np.isfinite(actions[k])][0]} at step {k}"
        )
    moving = cls.moving_objects()
    frames, coms, objects = [], [], {name: [] for name in moving}
    total, term, trunc, steps = 0.0, False, False, 0
    if gif:
        frames.append(render_frame(batch.sim, 0))
    for k, a in enumerate(actions):
        _, r, te, tr, _ = batch.step(a[None])
        total += float(r[0])
        steps += 1
        coms.append(batch.state.com[0].tolist())
        for name in moving:
            objects[name].append(batch.state.objects[name].com[0].tolist())
        if gif and (k % gif_every == 0 or te[0] or tr[0]):
            frames.append(render_frame(batch.sim, 0))
        term, trunc = bool(te[0]), bool(tr[0])
        if term or trunc:
            break
    out = {
        "task": cls.world,
        "total_reward": total,
        "steps": steps,
        "terminated": term,
        "truncated": trunc,
        "robot_com": coms,
    }
    if moving:
        out["objects_com"] = objects
    if gif:
        save_gif(frames, gif, fps=30)
        out["gif"] = str(gif)
    return out


def controller_actions(task, body, controller, path=None) -> np.ndarray:
    """The actions a (flat-view) controller takes in one deterministic episode; a one-line ``UserError``
    if its network does not fit ``body`` in ``task`` (trained for another body), naming ``path``."""
    check_controller_fits(task, body, controller, path)
    acts = []
    play_episode(task, body, controller, on_step=lambda batch, a, done: acts.append(np.asarray(a)[0]))
    return np.array(acts, dtype=np.float64)


def check_controller_fits(task, body, controller, path=None) -> None:
    """A one-line ``UserError`` unless a flat-view controller's network takes ``body``'s observations in
    ``task`` and gives an action per actuator of it."""
    policy = getattr(controller, "policy", None)
    want_obs, want_act = getattr(policy, "obs_dim", None), getattr(policy, "act_dim", None)
    if want_obs is None or want_act is None:
        return
    batch = TaskBatch(resolve_task(task), [body])
    n_obs, n_act = int(batch.observations().shape[-1]), int(batch.single_action_space.shape[0])
    if (n_obs, n_act) != (int(want_obs), int(want_act)):
        name = f"controller file {str(path)!r}" if path is not None else "the controller"
        raise UserError(
            f"{name} was trained for another body: its network drives {want_act} actuators from "
            f"{want_obs} observations, this body in {batch.task.world} "
            f"has {n_act} actuators and {n_obs} observations; give the body it was trained for "
            "(leave --body out to use it)"
        )


def load_actions(path) -> np.ndarray:
    """An actions ``.npy``; any problem is a one-line ``UserError`` naming the file."""
    path = Path(path)
    name = f"actions file {str(path)!r}"
    if not path.exists():
        raise UserError(f"{name} does not exist")
    if path.is_dir():
        raise UserError(f"{name} is a directory; give a .npy of shape (steps, actuators)")
    try:
        npy = is_npy_file(path)
        if npy:
            actions = np.load(path, allow_pickle=False)
    except OSError as exc:
        raise UserError(f"{name} could not be read: {exc.strerror or exc}") from None
    except (ValueError, EOFError) as exc:
        raise UserError(
            f"{name} is not a .npy array file ({str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__})"
        ) from None
    if not npy:
        raise UserError(
            f"{name} is not a .npy array file (it does not begin as numpy.save writes one); "
            "give a .npy of shape (steps, actuators)"
        )
    if not isinstance(actions, np.ndarray) or not np.issubdtype(actions.dtype, np.number):
        raise UserError(f"{name} does not hold a numeric array")
    if np.issubdtype(actions.dtype, np.complexfloating):
        raise UserError(f"{name} holds complex numbers ({actions.dtype}); actions are real numbers in [-1, 1]")
    return actions


def controller_body(controller, path) -> np.ndarray:
    """The body a saved (flat-view) controller was trained for; a one-line ``UserError`` if it has none."""
    body = getattr(controller, "data", {}).get("body")
    if body is None:
        raise UserError(f"controller file {str(path)!r} holds no body; give one with --body")
    try:
        return as_body_array(np.asarray(body))
    except (ValueError, TypeError) as exc:
        raise UserError(f"controller file {str(path)!r} holds an invalid body ({exc})") from None


def check_controller_task(task, controller, path) -> None:
    """A one-line ``UserError`` if the saved controller records another task than ``task`` (a task class)
    as the one it was trained on: its observations and rewards would be another task's."""
    recorded = getattr(controller, "data", {}).get("task")
    if recorded and recorded != task.world:
        raise UserError(
            f"controller file {str(path)!r} was trained on {recorded}, not {task.world}; give "
            f"--task {recorded} or a controller trained on {task.world}"
        )


def replay_gif(task, body, controller, path, every: int = 2):
    """One deterministic episode of ``controller`` on ``body``, written as a GIF; (return, steps)."""
    frames = []

    def record(batch, action, done):
        if batch.t[0] % every == 0 or done:
            frames.append(render_frame(batch.sim, 0))

    total, steps = play_episode(task, body, controller, on_step=record)
    save_gif(frames, path)
    return total, steps
