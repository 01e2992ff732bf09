"""The open-loop sine controller of MAP-Elites' robots, and its tuning by CMA-ES (the ``cma`` library).

A body's controller drives actuator ``i`` at step ``t`` of an episode with
``amplitude[i] * sin(2 pi t / period + phase[i])``: an amplitude in [0, 1] and a phase per actuator,
one period (in steps) shared by all, so every action lies in the task's action range [-1, 1]. It
reads no observation: it needs only to know when an episode starts, which the runner's test
episodes tell it by calling :meth:`SineController.reset` (``cuco_bench.envs.play_episode``).

CMA-ES searches the controller's ``2 n + 1`` numbers (``n`` actuators) as a vector ``x`` in
[-1, 1] (``cma``'s bound handling): ``amplitude = (x[:n] + 1) / 2``, ``phase = pi x[n:2n]``,
``period = lo + (x[2n] + 1) / 2 (hi - lo)``. :func:`tune_body` is one body's whole tuning, a
top-level function of plain data in and out, so the runner's map runs it in its workers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from cuco_bench.atomic import atomic_write
from cuco_bench.envs import VoxelVectorEnv
from cuco_bench.errors import UserError
from cuco_bench.rl.controller import read_torch_file

FORMAT = "cuco-bench-map-elites-sine/1"


def decode(x, n: int, period_range) -> tuple[np.ndarray, np.ndarray, float]:
    """(amplitude, phase, period) of the search vector ``x`` of a body with ``n`` actuators."""
    x = np.clip(np.asarray(x, dtype=np.float64), -1.0, 1.0)
    if x.shape != (2 * n + 1,):
        raise ValueError(f"a sine controller of {n} actuators has {2 * n + 1} parameters, got {x.shape}")
    lo, hi = float(period_range[0]), float(period_range[1])
    return (x[:n] + 1.0) / 2.0, math.pi * x[n : 2 * n], lo + (x[2 * n] + 1.0) / 2.0 * (hi - lo)


def sine_actions(amplitude, phase, period: float, t) -> np.ndarray:
    """The actions at steps ``t`` (an int, or an array over envs): shape ``(len(t), n)``."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    a = np.asarray(amplitude)[None] * np.sin(2.0 * math.pi * t[:, None] / float(period) + np.asarray(phase)[None])
    return np.clip(a, -1.0, 1.0)


class SineController:
    """``controller(obs) -> action`` on a batch of one, open loop: the action of the episode's step,
    which :meth:`reset` sets back to 0 (the runner calls it as every test episode starts)."""

    obs_view = "flat"
    FORMAT = FORMAT

    def __init__(self, amplitude, phase, period: float, body=None, task: str = ""):
        self.amplitude = np.asarray(amplitude, dtype=np.float64)
        self.phase = np.asarray(phase, dtype=np.float64)
        self.period = float(period)
        if self.amplitude.shape != self.phase.shape or self.amplitude.ndim != 1:
            raise ValueError("a sine controller needs as many phases as amplitudes")
        if not self.period > 0:
            raise ValueError(f"a sine controller's period must be > 0, got {period}")
        self.data = {"body": None if body is None else np.asarray(body).tolist(), "task": str(task)}
        self.t = 0

    @classmethod
    def from_x(cls, x, period_range, body=None, task: str = "") -> SineController:
        n = (len(x) - 1) // 2
        return cls(*decode(x, n, period_range), body=body, task=task)

    def reset(self) -> None:
        self.t = 0

    def __call__(self, obs):
        n = 1 if isinstance(obs, dict) else len(np.atleast_2d(obs))
        a = np.repeat(sine_actions(self.amplitude, self.phase, self.period, self.t), n, axis=0)
        self.t += 1
        return a  # float64: the actions CMA-ES scored, to the bit

    def save(self, path) -> Path:
        data = {
            "format": FORMAT,
            "amplitude": self.amplitude.tolist(),
            "phase": self.phase.tolist(),
            "period": self.period,
            **self.data,
        }
        return atomic_write(path, lambda tmp: torch.save(data, tmp))

    @classmethod
    def load(cls, path) -> SineController:
        """A file written by :meth:`save`, read with ``torch.load(weights_only=True)`` (no code runs)."""
        data = read_torch_file(path)
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise UserError(f"{str(path)!r} is not a map-elites sine controller file")
        return cls(data["amplitude"], data["phase"], data["period"], body=data.get("body"), task=data.get("task", ""))


def episode_returns(env, amplitude, phase, period) -> np.ndarray:
    """One episode of each env of ``env`` (a VoxelVectorEnv), env ``k`` driven by the sine of row ``k``:
    the returns of the first episodes (an env that finished early keeps stepping, its later rewards
    not counted, until the last one finishes)."""
    n_envs = env.num_envs
    env.reset()
    total, done, t = np.zeros(n_envs), np.zeros(n_envs, dtype=bool), 0
    while not done.all():
        a = np.clip(amplitude * np.sin(2.0 * math.pi * t / period[:, None] + phase), -1.0, 1.0)
        _, r, term, trunc, _ = env.step(a)
        total += np.where(done, 0.0, r)
        done |= term | trunc
        t += 1
    return total


def tune_body(
    task: str, body, seed: int, popsize: int, generations: int, sigma: float, period_range, parent=None
) -> dict:
    """CMA-ES over one body's sine controller: ``generations`` generations of ``popsize`` candidates,
    each scored by one episode (the task is deterministic). ``parent`` (optional): ``{"cells": the
    parent's actuator cells, "x": its tuned vector}``, whose values for the cells that are actuators in
    both start the search (the period too); the rest starts at 0. Returns plain data: the best
    candidate's ``x`` and ``fitness``, its ``cells`` (the body's actuator cells in action order), and the
    ``env_steps`` taken (at most ``popsize * generations * max_steps``)."""
    import cma  # (import cost: the registry loads this plugin to list it)

    env = VoxelVectorEnv(task, [np.asarray(body)] * int(popsize))
    cells = [tuple(int(v) for v in c) for c in env.batch.sim.worlds[0].act_cells]
    n = len(cells)
    x0 = np.zeros(2 * n + 1)
    if parent is not None:
        where = {tuple(c): k for k, c in enumerate(parent["cells"])}
        px, m = np.asarray(parent["x"], dtype=np.float64), len(parent["cells"])
        for i, c in enumerate(cells):
            if c in where:
                x0[i], x0[n + i] = px[where[c]], px[m + where[c]]
        x0[2 * n] = px[2 * m]
    gen = np.random.default_rng(int(seed))
    es = cma.CMAEvolutionStrategy(
        x0.tolist(),
        float(sigma),
        {
            "popsize": int(popsize),
            "bounds": [-1.0, 1.0],
            "verbose": -9,
            "seed": float("nan"),
            "randn": lambda *shape: gen.standard_normal(shape),
        },
    )
    best_x, best_f = x0, -math.inf
    for _ in range(int(generations)):
        xs = np.asarray(es.ask())
        amp, ph, per = zip(*(decode(x, n, period_range) for x in xs))
        f = episode_returns(env, np.array(amp), np.array(ph), np.array(per))
        es.tell(list(xs), (-f).tolist())  # cma minimises
        k = int(np.argmax(f))
        if f[k] > best_f:
            best_x, best_f = xs[k], float(f[k])
    return {
        "env_steps": int(env.env_steps),
        "fitness": best_f,
        "x": [float(v) for v in best_x],
        "cells": [list(c) for c in cells],
    }
