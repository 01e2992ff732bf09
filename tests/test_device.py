"""``--device``: where the networks learn. Everything runs on a CPU-only machine; the GPU checks run
where torch sees one."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from cli_calls import W3, in_process, one_error_line

from cuco_bench.rl.device import resolve_device

GPU = torch.cuda.is_available()


@pytest.mark.parametrize("name", ["tpu", "cuda:x", "cpu:0", "gpu", ""])
def test_an_unknown_device_is_one_line_naming_the_valid_ones(capsys, tmp_path, name):
    rc, _, err = in_process(
        capsys, "run", "--algo", "ga", "--task", "walker", "--scale", "smoke", "--results", tmp_path, "--device", name
    )
    assert rc == 2
    assert f"device {name!r} is not valid; valid devices: auto, cpu, cuda, cuda:N" in one_error_line(err)
    assert not any(tmp_path.iterdir())  # refused before anything ran


def test_auto_takes_a_gpu_only_when_there_is_one():
    assert resolve_device("auto").type == ("cuda" if GPU else "cpu")
    assert resolve_device("CPU") == torch.device("cpu")


@pytest.mark.skipif(GPU, reason="this machine has a GPU")
def test_cuda_without_a_gpu_says_so(capsys, tmp_path):
    body = tmp_path / "body.json"
    body.write_text(str(W3))
    rc, _, err = in_process(
        capsys,
        "train",
        "--task",
        "walker",
        "--body",
        body,
        "--scale",
        "smoke",
        "--device",
        "cuda",
        "--out",
        tmp_path / "c.pt",
    )
    assert rc == 2
    assert "sees no CUDA GPU on this machine; use --device cpu" in one_error_line(err)
    assert not (tmp_path / "c.pt").exists()


def _cuco_iteration(device):
    import dataclasses

    from cuco_bench.algorithms.cuco import CuCo, CuCoConfig

    from cuco_bench.algorithm import Context

    cfg = dataclasses.replace(CuCoConfig.preset("smoke"), stage_sizes="3")
    algo = CuCo("walker", cfg, 0, Context("walker", 10**9, "smoke", device=device))
    algo.step()
    return algo


@pytest.mark.skipif(not GPU, reason="needs a CUDA GPU")
def test_cuco_and_the_baselines_learn_on_a_gpu_and_their_files_load_on_the_cpu(tmp_path):
    from cuco_bench.algorithms.cuco.algorithm import CuCoController

    from cuco_bench.rl.controller import MLPController, controller_config, save_controller, train_controller

    algo = _cuco_iteration("cuda")
    assert next(algo.policy.parameters()).device.type == "cuda"
    design, controller = algo.best()
    controller.save(tmp_path / "cuco.pt")
    assert next(CuCoController.load(tmp_path / "cuco.pt").policy.parameters()).device.type == "cpu"
    res = train_controller("walker", W3, controller_config("smoke", num_updates=3), seed=0, device="cuda")
    assert all(v.device.type == "cpu" for v in res.state_dict.values())
    save_controller(res, tmp_path / "mlp.pt")
    c = MLPController.load(tmp_path / "mlp.pt")
    assert np.isfinite(c(np.zeros((1, c.policy.obs_dim), np.float32))).all()
