import json
import subprocess
import sys

import gymnasium
import numpy as np
import pytest

from cuco_bench.bodies import CELL_PROBS, body_hash, load_body, mutate_body, sample_body, save_body
from cuco_bench.sim import is_valid_body


def sine_actions(ref):
    b = ref["behaviour"]["Walker-v0/W5/sine_rng27"]
    k = np.arange(b["steps"])[:, None]
    return np.clip(1.1 + 0.5 * np.sin(2 * np.pi * k / 20 + np.array(b["phases"])), 0.6, 1.6) - 1.0, b


def test_walker_sine_through_gymnasium_make(ref):
    actions, b = sine_actions(ref)
    env = gymnasium.make("cuco_bench/Walker-v0", body=np.array(b["body_matrix"]))
    env.reset(seed=0)
    total = sum(env.step(a)[1] for a in actions)
    assert total == pytest.approx(4.660, rel=0.10)
    assert total == pytest.approx(b["total_reward"], abs=1e-6)  # float64 actions: EvoGym's own number


def test_walker_sine_through_the_rollout_cli(ref, tmp_path):
    actions, b = sine_actions(ref)
    np.save(tmp_path / "a.npy", actions)
    save_body(b["body_matrix"], tmp_path / "w5.json")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "cuco_bench",
            "rollout",
            "--task",
            "walker",
            "--body",
            str(tmp_path / "w5.json"),
            "--actions",
            str(tmp_path / "a.npy"),
            "--json",
            "--gif",
            str(tmp_path / "w.gif"),
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    res = json.loads(out)
    assert res["total_reward"] == pytest.approx(4.660, rel=0.10)
    assert res["steps"] == 500 and res["truncated"] and not res["terminated"]
    assert len(res["robot_com"]) == 500 and (tmp_path / "w.gif").stat().st_size > 0


def test_rollout_short_sequence_box_and_errors(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros((7, 4)))
    np.save(tmp_path / "bad.npy", np.zeros((7, 3)))
    np.save(tmp_path / "b.npy", np.array([[1, 1, 1], [3, 2, 3], [4, 0, 4]]))

    def run(*a):
        return subprocess.run([sys.executable, "-m", "cuco_bench", "rollout", *a], capture_output=True, text=True)

    r = run("--task", "pusher", "--body", str(tmp_path / "b.npy"), "--actions", str(tmp_path / "a.npy"), "--json")
    res = json.loads(r.stdout)
    assert res["steps"] == 7 and len(res["objects_com"]["package"]) == 7 and not res["truncated"]
    r = run("--task", "pusher", "--body", str(tmp_path / "b.npy"), "--actions", str(tmp_path / "bad.npy"))
    assert r.returncode == 2 and r.stderr.strip() == (
        "cuco-bench: error: actions must have shape (steps, 4) for this body (4 actuators), got (7, 3)"
    )
    r = run("--task", "swimmer", "--body", "x.json", "--actions", "a.npy")
    assert r.returncode == 2 and "unknown task 'swimmer'; valid tasks: walker" in r.stderr
    (tmp_path / "big.json").write_text(json.dumps(np.full((7, 7), 3).tolist()))
    r = run("--task", "climber", "--body", str(tmp_path / "big.json"), "--actions", str(tmp_path / "a.npy"))
    assert r.returncode == 2 and "larger than the 5x5" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_sampler_follows_evogym_s_distribution():
    rng = np.random.default_rng(0)
    bodies = [sample_body((5, 5), rng) for _ in range(300)]
    assert all(is_valid_body(b) for b in bodies)
    freq = np.bincount(np.concatenate([b.ravel() for b in bodies]), minlength=5) / (300 * 25)
    # cells are drawn from (3/7, 1/7, 1/7, 1/7, 1/7); keeping only connected bodies makes empty
    # cells rarer than 3/7, and leaves the four materials about equally likely
    assert 0.25 < freq[0] < CELL_PROBS[0] and freq[0] == freq.max()
    assert np.ptp(freq[1:]) < 0.03
    assert (
        sample_body((3, 3), np.random.default_rng(5)).tolist() == sample_body((3, 3), np.random.default_rng(5)).tolist()
    )


def test_mutation_rate_and_validity():
    rng = np.random.default_rng(1)
    parent = sample_body((7, 7), rng)
    changed = []
    for _ in range(200):
        child = mutate_body(parent, rng, rate=0.1)
        assert is_valid_body(child) and not np.array_equal(child, parent)
        changed.append((child != parent).mean())
    # a redrawn cell keeps its value with its own probability: one attempt changes 0.1 * (1 - p(same))
    # of the cells; an invalid attempt is mutated again (EvoGym's accumulating retries), so more in all
    # (about 0.22 for this parent; tests/test_baselines.py checks the retries against EvoGym's loop)
    assert 0.03 < np.mean(changed) < 0.35
    seen = {body_hash(parent)}
    for _ in range(20):
        c = mutate_body(parent, rng, exclude=seen)
        assert body_hash(c) not in seen
        seen.add(body_hash(c))


def test_hash_and_files(tmp_path):
    a = np.array([[3, 3], [0, 3]])
    assert body_hash(a) == body_hash(a.tolist()) != body_hash(np.array([[3, 3, 0], [0, 3, 0]]))
    save_body(a, tmp_path / "a.json")
    assert np.array_equal(load_body(tmp_path / "a.json"), a)
    np.save(tmp_path / "a.npy", a)
    assert np.array_equal(load_body(tmp_path / "a.npy"), a)
    (tmp_path / "bad.json").write_text("[[3, 3]")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_body(tmp_path / "bad.json")
