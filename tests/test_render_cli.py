import json
import subprocess
import sys

import numpy as np
from PIL import Image

from cuco_bench.sim import BatchSim, task_world
from cuco_bench.sim.render import body_image, render_frame, save_gif, save_png

W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]


def test_render_headless_png_and_gif(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    sim = BatchSim([task_world("Pusher-v0", W5)])
    frames = []
    for k in range(3):
        sim.step([np.full(16, 1.0 + 0.1 * k)])
        frames.append(render_frame(sim, size=(160, 90)))
    f = frames[0]
    assert f.shape == (90, 160, 3) and f.dtype == np.uint8
    assert len(np.unique(f.reshape(-1, 3), axis=0)) > 3  # background, terrain, box and robot colours
    png = save_png(f, tmp_path / "a.png")
    gif = save_gif(frames, tmp_path / "a.gif")
    assert Image.open(png).size == (160, 90)
    assert Image.open(gif).n_frames == 3
    img = body_image(W5, cell=10)
    assert img.shape == (52, 52, 3)


def test_bench_sim_json_lines():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "cuco_bench",
            "bench",
            "sim",
            "--json",
            "--seconds",
            "0.05",
            "--case",
            "walker_W5",
            "--case",
            "walker_W5_x64",
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    recs = [json.loads(line) for line in out.splitlines()]
    assert [r["case"] for r in recs] == ["walker_W5", "walker_W5_x64"]
    for r in recs:
        assert r["env_steps_per_s"] > 0 and r["worlds"] in (1, 64)


def test_cli_bad_input_is_one_clear_line():
    r = subprocess.run([sys.executable, "-m", "cuco_bench", "bench", "nope"], capture_output=True, text=True)
    assert r.returncode != 0 and "invalid choice: 'nope'" in r.stderr


def test_output_into_a_pipe_that_closed_is_not_an_error():
    """``cuco-bench algorithms | head -1``: the reader goes away; no traceback, exit 0."""
    import subprocess
    import sys

    p = subprocess.Popen(
        [sys.executable, "-m", "cuco_bench", "algorithms"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    p.stdout.close()  # before the command writes anything: its first print meets a closed pipe
    err = p.stderr.read().decode()
    assert p.wait() == 0 and "Traceback" not in err, err
