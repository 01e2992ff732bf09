"""MAP-Elites over bodies (a ``ribs`` grid archive), each body's open-loop sine controller tuned by
CMA-ES (``map_elites.controller``): the second example plugin of docs/plugins.md, an inner loop
other than PPO.

The archive's two behaviour descriptors of a body are

- its **actuator fraction**: the share of its voxels that are actuators (H or V), in [0, 1]
  (``bins_actuators`` cells), and
- its **voxel count**: how many cells of the design space it fills, in [1, H x W]
  (``bins_voxels`` cells),

and a cell keeps the body with the best tuned return. A step tunes ``batch_size`` bodies: random
valid ones while the archive is empty, then mutants (``cuco_bench.bodies.mutate_body``) of elites
picked uniformly from the archive; a child's CMA-ES starts from its parent's tuned controller on the
actuator cells they share (``inherit``). Each body's tuning is one job of the runner's map (in its
workers), whose env steps the map counts.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from cuco_bench.algorithm import AlgoConfig, Algorithm, WorkUnit
from cuco_bench.bodies import MAX_TRIES, body_hash, mutate_body, sample_body
from cuco_bench.errors import UserError
from cuco_bench.registry import resolve_task

from .controller import SineController, tune_body

ACTUATORS = (3, 4)  # EvoGym's cell types: 0 empty, 1 rigid, 2 soft, 3 H actuator, 4 V actuator


def measures(body) -> list[float]:
    """The body's behaviour descriptors: [actuator fraction, voxel count]."""
    b = np.asarray(body)
    filled = int(np.count_nonzero(b))
    return [float(np.isin(b, ACTUATORS).sum()) / max(filled, 1), float(filled)]


@dataclass
class MapElitesConfig(AlgoConfig):
    batch_size: int = 12  # bodies tuned per step
    mutation_rate: float = 0.1  # per-cell redraw probability of a child
    cma_popsize: int = 8  # CMA-ES candidates per generation (each one episode)
    cma_generations: int = 20  # CMA-ES generations per body
    cma_sigma: float = 0.3  # CMA-ES's initial step size, in the [-1, 1] search box
    period_min: float = 10.0  # the shared sine period's lower end, in env steps
    period_max: float = 40.0  # the shared sine period's upper end, in env steps
    bins_actuators: int = 10  # archive cells along the actuator fraction
    bins_voxels: int = 10  # ... and along the voxel count
    inherit: bool = True  # a child's CMA-ES starts from its parent's controller

    LIMITS = {
        "batch_size": (1, None),
        "mutation_rate": (1e-9, 1.0),
        "cma_popsize": (2, None),
        "cma_generations": (1, None),
        "cma_sigma": (1e-6, 2.0),
        "period_min": (2.0, None),
        "period_max": (2.0, None),
        "bins_actuators": (1, None),
        "bins_voxels": (1, None),
    }

    def validate(self):
        super().validate()
        if self.period_max < self.period_min:
            raise UserError(f"setting 'period_max' must be >= period_min ({self.period_min}), got {self.period_max}")
        return self

    @classmethod
    def preset(cls, scale):
        base = super().preset(scale)
        sizes = {
            "smoke": dict(batch_size=4, cma_popsize=4, cma_generations=2),
            "small": dict(batch_size=6, cma_popsize=6, cma_generations=4),
            "medium": dict(batch_size=12, cma_popsize=8, cma_generations=8),
        }
        return replace(base, **sizes.get(scale, {}))


class MapElites(Algorithm):
    """MAP-Elites over bodies (pyribs' grid archive of actuator fraction x voxel count), each body's
    open-loop sine controller tuned by CMA-ES (cma)."""

    Config = MapElitesConfig
    Controller = SineController  # loads the controller files best() saves
    partial_steps = True  # a step's tunings are checkpointed as they finish (step() reads only the state)

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.archive = self.new_archive()
        self.controllers = {}  # archive cell index -> {"x": tuned vector, "cells": actuator cells}
        self.seen: set = set()  # body_hash of every body drawn or made
        self.evaluated = 0

    # ---- the archive
    def new_archive(self):
        from ribs.archives import GridArchive  # (import cost: the registry loads this plugin to list it)

        h, w = self.task.design_space
        return GridArchive(
            solution_dim=h * w,
            dims=[self.config.bins_actuators, self.config.bins_voxels],
            ranges=[(0.0, 1.0), (1.0, float(h * w))],
            seed=self.run_seed % 2**32,
        )

    def elites(self) -> list[dict]:
        """The archive's elites in cell order: body, objective, cell index."""
        d = self.archive.data()
        h, w = self.task.design_space
        order = np.argsort(d["index"])
        return [
            {
                "index": int(d["index"][i]),
                "objective": float(d["objective"][i]),
                "body": np.rint(d["solution"][i]).astype(np.int64).reshape(h, w),
            }
            for i in order
        ]

    def add(self, body, result) -> None:
        """Offer a tuned body to the archive; keep its controller where it takes a cell."""
        add = self.archive.add_single(np.asarray(body, dtype=np.float64).ravel(), result["fitness"], measures(body))
        if int(add["status"]) > 0:
            self.controllers[int(self.archive.index_of_single(measures(body)))] = {
                "x": list(result["x"]),
                "cells": [list(c) for c in result["cells"]],
            }

    # ---- a step
    def propose(self) -> list:
        """The step's bodies and their parents' controllers (None for a random body)."""
        n, out = self.config.batch_size, []
        elites = self.elites()
        for _ in range(MAX_TRIES):
            if len(out) >= n:
                break
            if not elites:
                child, parent = sample_body(self.task.design_space, self.rng), None
                if body_hash(child) in self.seen:
                    continue
            else:
                e = elites[int(self.rng.integers(len(elites)))]
                child = mutate_body(e["body"], self.rng, rate=self.config.mutation_rate, exclude=self.seen)
                parent = self.controllers[e["index"]] if self.config.inherit else None
            self.seen.add(body_hash(child))
            out.append((child, parent))
        return out

    @classmethod
    def work_unit(cls, task, scale, config):
        """One body's tuning (at most ``cma_popsize x cma_generations`` episodes), ``batch_size`` a step."""
        steps = config.cma_popsize * config.cma_generations * int(resolve_task(task).max_steps)
        return WorkUnit(steps, int(config.batch_size), "body's tuning", "step")

    def job_cost(self) -> int:
        """The most env steps one body's tuning takes."""
        return self.work_unit(self.task, self.ctx.scale, self.config).steps

    def step(self) -> dict:
        c = self.config
        proposed = self.propose()
        seeds = self.child_seeds(len(proposed))
        jobs = [
            dict(
                task=self.task.world,
                body=child.tolist(),
                seed=s,
                popsize=c.cma_popsize,
                generations=c.cma_generations,
                sigma=c.cma_sigma,
                period_range=[c.period_min, c.period_max],
                parent=parent,
            )
            for (child, parent), s in zip(proposed, seeds)
        ]
        results = self.map(tune_body, jobs, self.job_cost())
        scores = []
        for (child, _), r in zip(proposed, results):
            if r is not None:
                self.evaluated += 1
                scores.append(r["fitness"])
                self.add(child, r)
        best = self.best_elite()
        return {
            "best_score": best["objective"] if best is not None else float("nan"),
            "eval_score": max(scores) if scores else float("nan"),
            "best_body": best["body"].tolist() if best is not None else None,
            "robots_evaluated": self.evaluated,
            **self.archive_stats(),
            "scores": [round(float(s), 4) for s in scores],
        }

    def map(self, fn, jobs, cost) -> list:
        """The runner's map of ``fn`` over ``jobs``, none costing more than ``cost`` env steps."""
        return self.ctx.map(fn, jobs, cost)

    # ---- the result
    def best_elite(self) -> dict | None:
        elites = self.elites()
        return max(elites, key=lambda e: (e["objective"], -e["index"])) if elites else None

    def best(self):
        e = self.best_elite()
        if e is None:
            return None, None
        c = self.config
        ctrl = SineController.from_x(
            self.controllers[e["index"]]["x"], (c.period_min, c.period_max), body=e["body"], task=self.task.world
        )
        return e["body"], ctrl

    def archive_stats(self) -> dict:
        """The archive's size, coverage (filled share of its cells) and QD score (the sum of its elites'
        returns), summed in cell order: the same after a resume rebuilds the archive."""
        elites = self.elites()
        return {
            "archive_size": len(elites),
            "coverage": round(len(elites) / int(self.archive.cells), 6),
            "qd_score": float(sum(e["objective"] for e in elites)),
        }

    def summary(self) -> dict:
        return self.archive_stats()

    # ---- state (plain data: the runner reads checkpoints with torch.load(weights_only=True))
    def state_dict(self) -> dict:
        return {
            "rng": self.rng_state(),
            "seen": sorted(self.seen),
            "evaluated": int(self.evaluated),
            "elites": [
                {"body": e["body"].tolist(), "objective": e["objective"], "controller": self.controllers[e["index"]]}
                for e in self.elites()
            ],
        }

    def load_state_dict(self, state: dict) -> None:
        self.set_rng_state(state["rng"])
        self.seen, self.evaluated = set(state["seen"]), int(state["evaluated"])
        self.archive, self.controllers = self.new_archive(), {}
        for e in state["elites"]:
            self.add(np.asarray(e["body"]), {"fitness": e["objective"], **e["controller"]})
