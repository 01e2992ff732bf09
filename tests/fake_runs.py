"""Run directories written by hand, as the reports read them: a config, and a progress row or a summary."""

import json


def fake_run(root, task, algo, seed, score=None, scale="smoke", no_body=False):
    d = root / scale / task / algo / f"seed-{seed}"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"task": task, "algo": algo, "seed": seed, "scale": scale, "budget": 1}))
    if score is None:
        (d / "progress.csv").write_text("step,env_steps,best_score\n1,10,0.5\n")
    else:
        (d / "summary.json").write_text(
            json.dumps({"status": "finished", "final_score": score, "best_body": None if no_body else [[3]]})
        )
