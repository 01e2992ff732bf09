"""CuCo's own view of a run for ``cuco-bench show``: the control policy's attention (paper Appendix C).
The core calls it through the controller's ``views`` hook and knows nothing of attention."""

from __future__ import annotations

import numpy as np
import torch

from cuco_bench.atomic import atomic_write
from cuco_bench.envs import TaskBatch
from cuco_bench.registry import resolve_task


def attention_png(task, body, controller, step: int, path):
    """A heatmap of the control policy's attention (paper Appendix C) at ``step`` of a replay."""
    import matplotlib  # (import cost: the registry loads this plugin to list it; Agg chosen before pyplot)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # (the same)

    batch = TaskBatch(resolve_task(task), [body], obs_view="modular", design_shape=controller.design_shape)
    obs = batch.observations()
    for _ in range(step):
        obs, _, term, trunc, _ = batch.step(controller(obs))
        if term[0] or trunc[0]:
            break
    n, G = obs["tokens"].shape[:2]
    full = {
        "phase": np.zeros((n, 1), np.float32),
        "design": np.zeros((n, G, 9), np.float32),
        **obs,
        "act_mask": np.zeros((n, G), np.int8),
    }
    x = controller.norm(full, update=False)
    with torch.no_grad():
        w = controller.policy.actor.attention_weights(torch.as_tensor(x["tokens"]), torch.as_tensor(x["mask"]).bool())[
            0
        ].numpy()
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
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    finally:
        plt.close(fig)
