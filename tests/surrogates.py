"""Cheap surrogate fitnesses (no physics) for the population baselines: a stand-in for the runner's
context, and the check that an algorithm resumed from its checkpoint makes the same next steps."""

import io

import numpy as np
import torch

from cuco_bench.registry import resolve_task
from cuco_bench.rl.controller import ControllerResult
from cuco_bench.store import check_plain

TARGET = np.array([[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]])


def match(body):
    return float((np.asarray(body) == TARGET).sum())


class SurrogateContext:
    """A stand-in for the runner's context: fitness = a function of the body, one step per robot."""

    def __init__(self, task, budget, f=match):
        self.task, self.budget, self.f, self.spent, self.bodies = resolve_task(task), budget, f, 0, []

    @property
    def remaining(self):
        return max(self.budget - self.spent, 0)

    @property
    def exhausted(self):
        return self.spent >= self.budget

    def train(self, bodies, seeds, cfg):
        out = []
        for b in bodies:
            if self.exhausted:
                out.append(None)
                continue
            self.spent += 1
            self.bodies.append(np.asarray(b))
            out.append(
                ControllerResult(
                    task=self.task.world,
                    body=np.asarray(b).tolist(),
                    fitness=self.f(b),
                    best_update=1,
                    policy_spec={},
                    state_dict={"w": torch.zeros(2)},
                    obs_norm=None,
                    env_steps=1,
                    eval_steps=0,
                )
            )
        return out


def checkpoint_round_trip(state):
    """``state`` as the runner's checkpoint stores and reads it: torch.save, then weights_only=True."""
    check_plain(state)
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)


def resumes_exactly(cls, seed, budget, steps_before, steps_after, task="up_stepper"):
    """Run ``cls`` for ``steps_before`` steps, checkpoint it, and check that a fresh instance loaded from
    the checkpoint makes the same next ``steps_after`` steps (same bodies, same records)."""
    ctx1 = SurrogateContext(task, budget)
    a1 = cls(task, cls.Config.preset("smoke"), seed, ctx1)
    for _ in range(steps_before):
        a1.step()
    state = checkpoint_round_trip(a1.state_dict())
    ctx2 = SurrogateContext(task, budget)
    ctx2.spent = ctx1.spent
    a2 = cls(task, cls.Config.preset("smoke"), seed + 99, ctx2)
    a2.load_state_dict(state)
    n1 = len(ctx1.bodies)
    rec1 = [a1.step() for _ in range(steps_after)]
    rec2 = [a2.step() for _ in range(steps_after)]
    assert len(ctx2.bodies) > 0
    assert [b.tolist() for b in ctx1.bodies[n1:]] == [b.tolist() for b in ctx2.bodies]
    assert rec1 == rec2
    return a1, a2
