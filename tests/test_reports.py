"""Table 1 from run directories: means, standard errors, bold, stars, gaps with footnotes."""

import json
from pathlib import Path

import pytest
from cuco_bench.reports.figures import run_main
from cuco_bench.reports.paper import UPPER_BOUND
from cuco_bench.reports.table1 import aggregate, main, render
from fake_runs import fake_run

from cuco_bench.results import load_runs


def campaign_run(root, algo, seed, cols, rows, summary=None, task="pusher"):
    """A paper-scale campaign run directory under root/paper/<task>/: config, progress rows, summary."""
    import csv

    d = root / "paper" / task / algo / f"seed-{seed}"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"budget": 24576000}))
    with open(d / "progress.csv", "w", newline="") as f:
        csv.writer(f).writerows([cols, *rows])
    if summary is not None:
        (d / "summary.json").write_text(json.dumps(summary))
    return d


def test_table1_from_run_directories(tmp_path):
    for seed, s in enumerate([10.5, 10.6]):
        fake_run(tmp_path, "walker", "ga", seed, s)
    fake_run(tmp_path, "walker", "bo", 0, 3.0)
    fake_run(tmp_path, "walker", "cuco", 0)  # started, not finished
    fake_run(tmp_path, "walker", "bo", 1)  # a second seed still running beside a finished one
    fake_run(tmp_path, "walker", "cuco-ncu", 0, 0.0, no_body=True)  # never a valid design: 0, marked
    agg = aggregate(load_runs(tmp_path / "smoke"))
    mean, se, n, partial, _ = agg["walker"]["ga"]
    assert (round(mean, 3), round(se, 3), n, partial) == (10.55, 0.05, 2, 0)
    assert agg["walker"]["cuco"][2:4] == (0, 1)
    assert agg["walker"]["cuco-ncu"][2:] == (1, 0, 1)
    md, tex = render(agg, "smoke", "seeds 0, 1")
    row = next(line for line in md.splitlines() if line.startswith("| Walker"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "—¹" and cells[3] == "0.00 ± –⁴"  # partial run; a finished run without a body
    assert cells[5] == "**\\*10.55 ± 0.05**" and 10.55 >= UPPER_BOUND["walker"]  # best mean, bound reached
    assert cells[9] == "3.00 ± –³"  # one seed: no standard error; one more unfinished
    assert cells[7] == "—²"  # no run at all
    for note in ("¹ runs started but not finished", "² no run", "³ the mean of the finished", "⁴ runs in which"):
        assert note in md
    assert "not a gap: Walker CuCo-NCU 1/1." in md
    assert r"\textbf{$^*$10.55 $\pm$ 0.05}" in tex
    assert main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "table1.md").exists() and (tmp_path / "out" / "table1.tex").exists()
    assert (
        main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(tmp_path / "out"), "--require-complete"])
        == 1
    )  # gaps: CI's smoke table fails


def test_curves_from_progress_logs(tmp_path):
    import numpy as np
    from cuco_bench.reports.curves import curve
    from cuco_bench.reports.curves import main as curves_main

    from cuco_bench.results import load_progress

    for seed, rows in enumerate([[(100, 1.0), (200, 2.0)], [(100, 3.0), (300, 4.0)]]):
        d = tmp_path / "smoke" / "walker" / "ga" / f"seed-{seed}"
        d.mkdir(parents=True)
        (d / "config.json").write_text(
            json.dumps({"task": "walker", "algo": "ga", "seed": seed, "scale": "smoke", "budget": 300})
        )
        (d / "progress.csv").write_text(
            "step,env_steps,best_score\n" + "".join(f"{i + 1},{x},{y}\n" for i, (x, y) in enumerate(rows))
        )
    prog = load_progress(tmp_path / "smoke")
    mean, se, n = curve(prog, "walker", "ga", np.array([50, 150, 250]))
    assert np.isnan(mean[0]) and mean[1] == 2.0 and mean[2] == 2.5 and n.tolist() == [0, 2, 2]
    assert curves_main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "curves.png").exists() and (tmp_path / "o" / "curves.pdf").exists()


def test_gallery_from_run_directories(tmp_path):
    from cuco_bench.reports.gallery import best_runs, finished_counts
    from cuco_bench.reports.gallery import main as gallery_main

    for seed, score in enumerate([1.0, 2.0]):
        fake_run(tmp_path, "climber", "ga", seed, score)
        (tmp_path / "smoke" / "climber" / "ga" / f"seed-{seed}" / "best_body.json").write_text(
            json.dumps([[3, seed + 1]])
        )
    # CuCo-NCU: the best score (0) is a run that never had a valid design, so no body: the next run's
    fake_run(tmp_path, "climber", "cuco-ncu", 0, 0.0, no_body=True)
    fake_run(tmp_path, "climber", "cuco-ncu", 1, -0.25)
    (tmp_path / "smoke" / "climber" / "cuco-ncu" / "seed-1" / "best_body.json").write_text(json.dumps([[4]]))
    for seed in range(2):  # CuCo: no run had a valid design
        fake_run(tmp_path, "climber", "cuco", seed, 0.0, no_body=True)
    runs = load_runs(tmp_path / "smoke")
    best = best_runs(runs)
    assert best[("climber", "ga")] == (2.0, [[3, 2]], 1)
    assert best[("climber", "cuco-ncu")] == (-0.25, [[4]], 1)
    assert ("climber", "cuco") not in best and finished_counts(runs)[("climber", "cuco")] == 2
    assert gallery_main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "gallery.png").exists()


def test_iqm_and_aggregate(tmp_path, monkeypatch):
    import numpy as np
    from cuco_bench.reports import normalisation
    from cuco_bench.reports.aggregate import iqm, iqm_ci, normalised_scores
    from cuco_bench.reports.aggregate import main as agg_main

    assert iqm([0, 1, 2, 3, 100, -100, 1.5, 2.5]) == np.mean([1, 1.5, 2, 2.5])
    record = tmp_path / "random_search.json"  # smoke's references: random search scored 1.0 on Walker
    record.write_text(json.dumps({"scales": {"smoke": {"walker": {"mean": 1.0, "runs": {"0": 1.0}}}}}))
    monkeypatch.setattr(normalisation, "RECORD", record)
    for seed, (a, b) in enumerate([(1.0, 3.0), (2.0, 4.0), (1.5, 5.0)]):
        fake_run(tmp_path, "walker", "ga", seed, a)
        fake_run(tmp_path, "walker", "bo", seed, b)
    scores = normalised_scores(load_runs(tmp_path / "smoke"))
    one = UPPER_BOUND["walker"]  # Table 1's best (10.46) reaches Walker's bound: 1 is the bound
    assert scores["ga"]["walker"].tolist() == [0.0, 1 / (one - 1), 0.5 / (one - 1)]
    fake_run(tmp_path, "walker", "bo", 3, 10.0)  # a run more moves no other run's normalised score
    again = normalised_scores(load_runs(tmp_path / "smoke"))
    assert again["ga"]["walker"].tolist() == scores["ga"]["walker"].tolist()
    assert again["bo"]["walker"][:3].tolist() == scores["bo"]["walker"].tolist()
    v, lo, hi = iqm_ci(scores["bo"], np.random.default_rng(0), reps=200)
    assert lo <= v <= hi and v > iqm_ci(scores["ga"], np.random.default_rng(0), reps=200)[0]
    assert (
        agg_main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(tmp_path / "o"), "--reps", "500"]) == 0
    )
    md = (tmp_path / "o" / "aggregate.md").read_text()
    assert "| BO |" in md and "P(X > Y)" in md
    assert "| Walker | 1.0000 | 10.45 | random search at smoke: mean of 1 run(s) (seeds 0); upper bound 10.45" in md
    assert (tmp_path / "o" / "aggregate.png").exists()


def test_ablation_figures_from_the_variants_runs(tmp_path):
    from cuco_bench.reports.ablations import FIGURES, from_stage
    from cuco_bench.reports.ablations import main as ablations_main

    from cuco_bench.results import load_progress

    for algo, rows in {
        "cuco": [(1, 100, 1.0), (2, 200, 0.5), (2, 300, 2.0)],
        "cuco-nid": [(1, 100, 1.0), (2, 300, 1.5)],
        "cuco-ncu": [(1, 300, 0.2)],
    }.items():
        d = tmp_path / "smoke" / "walker" / algo / "seed-0"
        d.mkdir(parents=True)
        (d / "config.json").write_text(
            json.dumps({"task": "walker", "algo": algo, "seed": 0, "scale": "smoke", "budget": 300})
        )
        (d / "progress.csv").write_text(
            "step,stage,env_steps,best_score\n" + "".join(f"{i + 1},{s},{x},{y}\n" for i, (s, x, y) in enumerate(rows))
        )
    prog = load_progress(tmp_path / "smoke")
    later = from_stage(prog, 2)
    assert sorted(later[later.algo == "cuco"].env_steps) == [200, 300]  # stage 1 rows dropped ...
    assert list(later[later.algo == "cuco-ncu"].env_steps) == [300]  # ... a one-stage run kept whole
    out = tmp_path / "o"
    assert ablations_main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(out)]) == 0
    for name in FIGURES:  # pusher has no runs at all: an empty panel that says so, no crash
        assert (out / f"{name}.png").exists() and (out / f"{name}.pdf").exists()


def test_stage_times_split_each_iteration(tmp_path):
    from cuco_bench.reports.stage_times import main as times_main
    from cuco_bench.reports.stage_times import per_iteration

    from cuco_bench.results import load_progress

    d = tmp_path / "smoke" / "walker" / "cuco" / "seed-0"
    d.mkdir(parents=True)
    (d / "config.json").write_text(
        json.dumps({"task": "walker", "algo": "cuco", "seed": 0, "scale": "smoke", "budget": 4})
    )
    # cumulative seconds per stage; stage 2 restarts the counters, and so does a resume (row 4)
    (d / "progress.csv").write_text(
        "step,env_steps,stage,size,rollout_s,update_s\n"
        "1,1,1,3,2.0,1.0\n2,2,1,3,4.0,3.0\n3,3,2,5,5.0,4.0\n4,4,2,5,1.0,2.0\n"
    )
    rows = per_iteration(load_progress(tmp_path / "smoke"))
    assert rows["rollout_it"].tolist() == [2.0, 2.0, 5.0, 1.0] and rows["update_it"].tolist() == [1.0, 2.0, 4.0, 2.0]
    assert times_main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(tmp_path / "o")]) == 0
    md = (tmp_path / "o" / "cuco_stage_times.md").read_text()
    assert (
        "| walker | cuco | 1 | 3×3 | 2 | 3.5 | 2.0 | 1.5 |" in md
        and "| walker | cuco | 2 | 5×5 | 2 | 6.0 | 3.0 | 3.0 |" in md
    )


def test_ranking_against_the_paper():
    import math

    from cuco_bench.reports.table1 import kendall_tau

    a = {"x": 3.0, "y": 2.0, "z": 1.0}
    assert kendall_tau(a, {"x": 30, "y": 20, "z": 10}) == 1.0
    assert kendall_tau(a, {"x": 1, "y": 2, "z": 3}) == -1.0
    assert math.isclose(kendall_tau(a, {"x": 2, "y": 2, "z": 1}), 2 / math.sqrt(6))  # a tie in one order
    assert math.isnan(kendall_tau({"x": 1.0, "y": math.nan}, {"x": 1, "y": 2}))  # fewer than 2 shared


def test_export_keeps_the_summaries_not_the_checkpoints(tmp_path):
    from cuco_bench.reports.export import export
    from cuco_bench.reports.table1 import aggregate

    fake_run(tmp_path, "walker", "ga", 0, 1.5)
    run = tmp_path / "smoke" / "walker" / "ga" / "seed-0"
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "ckpt-1.pt").write_bytes(b"x")
    (run / "best_controller.pt").write_bytes(b"x")
    assert export(tmp_path, "smoke", tmp_path / "pub") == 1
    copied = tmp_path / "pub" / "smoke" / "walker" / "ga" / "seed-0"
    assert sorted(p.name for p in copied.iterdir()) == ["config.json", "summary.json"]
    assert aggregate(load_runs(tmp_path / "pub" / "smoke"))["walker"]["ga"][:3] == (1.5, 0.0, 1)


def test_export_replaces_what_was_published(tmp_path):
    """The published runs are those the reports were drawn from: a run of another variant, or one
    renamed since, does not stay behind; exporting nothing keeps what was published."""
    from cuco_bench.reports.export import export

    fake_run(tmp_path / "a", "walker", "ga", 0, 1.5)
    fake_run(tmp_path / "b", "walker", "ga+corrected", 0, 2.5)
    pub = tmp_path / "pub" / "smoke" / "walker"
    assert export(tmp_path / "a", "smoke", tmp_path / "pub") == 1
    assert export(tmp_path / "b", "smoke", tmp_path / "pub", "corrected") == 1
    assert sorted(p.name for p in pub.iterdir()) == ["ga+corrected"]
    assert export(tmp_path / "a", "smoke", tmp_path / "pub", "corrected") == 0
    assert sorted(p.name for p in pub.iterdir()) == ["ga+corrected"]
    assert sorted(p.name for p in (tmp_path / "pub").iterdir()) == ["smoke"]


def test_the_campaign_report_reads_a_run_whose_first_step_is_unfinished(tmp_path):
    """A GA generation at paper scale is 12 robots: for a while its run has a header and no row. A run
    a live process holds is running; one the queue's stop-after paused says so; others are unfinished."""
    import os
    import socket

    from cuco_bench.reports.campaign import main as campaign_main

    cuco_cols = ["step", "env_steps", "wall_time", "stage", "size", "iteration", "eval_score", "best_score"]
    cuco_rows = [[1, 8192, 20.0, 1, 3, 1, "", 0.1], [2, 16384, 40.0, 1, 3, 2, 0.5, 0.5]]
    campaign_run(tmp_path, "cuco", 0, cuco_cols, cuco_rows)
    campaign_run(tmp_path, "cuco", 1, cuco_cols, cuco_rows)
    live = campaign_run(tmp_path, "cuco+corrected", 0, cuco_cols, cuco_rows)
    (live / ".lock").write_text(f"{socket.gethostname()} {os.getpid()}")
    (tmp_path / "queue").write_text("pusher cuco 1 stop-after=2\npusher cuco 1\n")
    campaign_run(tmp_path, "ga", 0, ["step", "env_steps", "wall_time", "generation", "best_score"], [])
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    table = (tmp_path / "out" / "pusher.md").read_text()
    assert "| GA | official | 0 | unfinished | started; its first step has not finished yet |" in table
    assert "| CuCo | official | 0 | unfinished (3x3 stage, best so far 0.50) | 2 iterations" in table
    assert "| CuCo | official | 1 | paused at stop-after=2 (3x3 stage, best so far 0.50) | 2 iterations" in table
    assert "| CuCo | corrected | 0 | running (3x3 stage, best so far 0.50) | 2 iterations" in table
    assert "| CPPN-NEAT | — | — | — | not started |" in table


def test_the_campaign_report_gives_the_hours_of_each_stage_and_generation(tmp_path):
    from cuco_bench.reports.campaign import main as campaign_main

    runs = {
        "cuco": (
            ["step", "env_steps", "wall_time", "stage", "size", "iteration", "eval_score", "best_score"],
            [
                [1, 8192, 1800.0, 1, 3, 1, 0.1, 0.1],
                [2, 16384, 3600.0, 1, 3, 2, "", 0.1],
                [3, 24576, 9000.0, 2, 5, 3, 0.2, 0.2],
            ],
        ),
        "ga": (
            ["step", "env_steps", "wall_time", "generation", "best_score"],
            [[1, 6150144, 5400.0, 0, 8.5], [2, 12300288, 12600.0, 1, 9.0]],
        ),
    }
    for algo, (cols, rows) in runs.items():
        campaign_run(tmp_path, algo, 0, cols, rows)
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    table = (tmp_path / "out" / "pusher.md").read_text()
    for line in [
        "- CuCo (official), seed 0, 3x3 stage: 2 steps, 1.00 h",
        "- CuCo (official), seed 0, 5x5 stage: 1 step, 1.50 h",
        "- GA (official), seed 0, generation 0: 1 step, 1.50 h",
        "- GA (official), seed 0, generation 1: 1 step, 2.00 h",
        "| 2 generations, ",
        # CuCo's best score is its stage's: the cell names the stage and how the last one ended
        "| CuCo | official | 0 | unfinished (5x5 stage, best so far 0.20; 3x3 stage ended at 0.10) | 3 iterations",
    ]:
        assert line in table, line


def test_the_campaign_report_gives_each_stages_end_best_and_training_score(tmp_path):
    """Beside a stage's latest evaluation (which can dip on a body training never builds), the stage's
    best and its training score at the logged iterations (every 10th) of its last 50, for ours and the
    official runs alike."""
    from cuco_bench.reports.campaign import main as campaign_main
    from cuco_bench.reports.campaign_runs import read_run, stage_summary

    cols = ["step", "env_steps", "wall_time", "stage", "size", "iteration", "train_score", "eval_score", "best_score"]
    rows = [
        [i, 8192 * i, 20.0 * i, 1, 3, i, float(i), (9.0 if i == 30 else 1.0) if i % 10 == 0 else "", 1.0]
        for i in range(1, 71)
    ]
    rows += [[i, 8192 * i, 20.0 * i, 2, 5, i, 2.0, 0.5 if i % 10 == 0 else "", 0.5] for i in range(71, 81)]
    d = campaign_run(tmp_path, "cuco", 0, cols, rows)
    # 3x3: last evaluation 1.0 at 70, best 9.0 (at 30), training score at 20, 30, ..., 70: 45
    assert stage_summary(read_run(d)) == {3: (70, 1.0, 9.0, 45.0), 5: (10, 0.5, 0.5, 2.0)}
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    table = (tmp_path / "out" / "pusher.md").read_text()
    assert "- 3x3: 1.00 at iteration 70 (best 9.00; training score 45.00, iterations 20–70)" in table
    assert (
        "| 101 | 6.59 | 7.46 | 12.80 | 6.92 / 7.46 / 12.84 | 6.19 / 6.93 / 10.88 | 17,922 / 16,410 / 16,415 |" in table
    )


def test_the_campaign_report_draws_each_stages_last_design_and_the_best_body(tmp_path):
    """pusher_bodies.png: CuCo's design at the last evaluation of each stage reached (the finished
    stage's, not a later unevaluated row's), GA's best body from its summary once finished."""
    from cuco_bench.reports.campaign import bodies
    from cuco_bench.reports.campaign import main as campaign_main
    from cuco_bench.reports.campaign_runs import as_numbers, read_run

    root = tmp_path / "paper" / "pusher"
    s3, s3_late, s5 = [[3, 3, 4]] * 3, [[3, 4, 4]] * 3, [[0, 1, 1, 1, 0]] + [[3, 3, 4, 3, 3]] * 4
    cuco_cols = ["step", "env_steps", "wall_time", "stage", "size", "iteration", "eval_score", "best_score", "design"]
    cuco_rows = [
        [1, 8192, 10.0, 1, 3, 1, 0.5, 0.5, json.dumps(s3_late)],
        [2, 16384, 20.0, 1, 3, 2, 0.7, 0.7, json.dumps(s3)],
        [3, 24576, 30.0, 1, 3, 3, "", 0.7, ""],  # no evaluation: no design
        [4, 32768, 40.0, 2, 5, 4, 0.1, 0.1, json.dumps(s5)],
    ]
    ga_best = [[1, 0, 3], [2, 3, 1], [0, 1, 0]]
    campaign_run(tmp_path, "cuco", 0, cuco_cols, cuco_rows)
    campaign_run(
        tmp_path,
        "ga",
        0,
        ["step", "env_steps", "wall_time", "generation", "best_score", "best_body", "scores"],
        [[1, 512512, 100.0, 0, 8.5, json.dumps(ga_best), "[8.5, 3.25]"]],
        summary={"final_score": 12.5, "best_body": ga_best},
    )
    runs = {m: {0: read_run(root / m / "seed-0")} for m in ("cuco", "ga")}
    assert bodies(runs) == [
        ("CuCo (official), seed 0, 3x3 stage", s3, "0.70 at iteration 2"),
        ("CuCo (official), seed 0, 5x5 stage (unfinished)", s5, "0.10 at iteration 1"),
        ("GA (official), seed 0, best body", ga_best, "12.50 (final test)"),
    ]
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "pusher_bodies.png").stat().st_size > 0
    assert as_numbers(runs["ga"][0]["rows"][0]["scores"]) == [8.5, 3.25] and as_numbers("") == []


def test_the_campaign_report_gives_each_seed_a_row_and_the_mean_of_the_finished_ones(tmp_path):
    from cuco_bench.reports.campaign import bodies
    from cuco_bench.reports.campaign import main as campaign_main
    from cuco_bench.reports.campaign_runs import read_runs

    root = tmp_path / "paper" / "pusher"
    ga_cols = ["step", "env_steps", "wall_time", "generation", "best_score", "best_body", "scores"]
    for seed, final in [(0, 12.0), (1, 10.0)]:
        campaign_run(
            tmp_path,
            "ga",
            seed,
            ga_cols,
            [[1, 24576000, 3600.0, 0, final, json.dumps([[3, 3]]), f"[{final}]"]],
            summary={"final_score": final, "best_body": [[3, 3]]},
        )
    campaign_run(
        tmp_path,
        "cuco",
        1,
        ["step", "env_steps", "wall_time", "stage", "size", "iteration", "eval_score", "best_score", "design"],
        [[1, 8192, 20.0, 1, 3, 1, 0.25, 0.25, json.dumps([[3, 4]])]],
    )
    (root / "ga" / "seed-x").mkdir()  # not a seed: ignored
    runs = read_runs(root)
    assert {m: sorted(s) for m, s in runs.items()} == {"cuco": [1], "ga": [0, 1]}
    assert [t for t, _, _ in bodies(runs)] == [
        "CuCo (official), seed 1, 3x3 stage (unfinished)",
        "GA (official), seed 0, best body",
        "GA (official), seed 1, best body",
    ]
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    table = (tmp_path / "out" / "pusher.md").read_text()
    for line in [
        "| GA | official | 0 | 12.00 | finished: ",
        "| GA | official | 1 | 10.00 | finished: ",
        "| GA | official | mean of 2 finished | 11.00 ± 1.00 | |",
        "| CuCo | official | 1 | unfinished (3x3 stage, best so far 0.25)",
        "Ours, CuCo (official), seed 1: the latest evaluation",
        "(seeds 0, 1)",
    ]:
        assert line in table, line
    assert "| CuCo | official | 0 |" not in table
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "one"), "--seeds", "1"]) == 0
    assert "| GA | official | 0 |" not in (tmp_path / "one" / "pusher.md").read_text()


def test_methods_and_their_variants_have_one_name_and_label():
    from cuco_bench.reports.paper import method_label, method_name, split_method, variant_caption, variant_note

    assert split_method("cuco+corrected") == ("cuco", "corrected") and split_method("cuco-ncu") == ("cuco-ncu", "")
    assert method_name("ga", "corrected") == "ga+corrected" and method_name("ga", "official") == "ga"
    assert method_label("cuco+corrected") == "CuCo (corrected)" and method_label("cuco") == "CuCo"
    assert method_label("bo+corrected-v0") == "BO (corrected-v0)"
    assert variant_note("corrected") == (
        "corrected: cuco-bench's three corrections of the official code (see docs/validation.md)"
    )
    assert variant_note("corrected-v0") == (
        "corrected-v0: the corrected variant before issue 26 changed BO, CuCo-NCU and CuCo-NAT"
    )
    assert variant_caption("").startswith("variant: official — ")


def test_table1_reads_the_folders_of_the_variant_it_is_asked_for(tmp_path):
    """--variant corrected: the <method>+corrected runs, never the plain ones, and the header says so;
    a method whose runs are of another variant (corrected-v0) is a gap that names it."""
    for seed, score in enumerate([5.0, 6.0]):
        fake_run(tmp_path, "walker", "ga+corrected", seed, score)
    fake_run(tmp_path, "walker", "ga", 0, 1.0)
    fake_run(tmp_path, "walker", "bo+corrected-v0", 0, 3.0)
    out = tmp_path / "corrected"
    assert main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(out), "--variant", "corrected"]) == 0
    md, tex = (out / "table1.md").read_text(), (out / "table1.tex").read_text()
    assert md.startswith("Table 1 at scale `smoke`, variant: corrected — cuco-bench's three corrections")
    assert "| GA (ours, corrected) | GA (paper) |" in md and "variant: corrected" in tex
    cells = [
        c.strip() for c in next(line for line in md.splitlines() if line.startswith("| Walker")).strip("|").split("|")
    ]
    assert cells[5] == "**5.50 ± 0.50**" and cells[9] == "—²"  # GA's two corrected seeds; no BO
    assert "runs of other variants: BO: corrected-v0" in md
    assert (
        "CuCo-NCU runs the official 3000 iterations on every task, so on the two-stage tasks (UpStepper, "
        "PlatformJumper, Thrower, Climber) it spends 1.5x CuCo's budget of env steps."
    ) in md
    plain = tmp_path / "plain"
    assert main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(plain)]) == 0
    md = (plain / "table1.md").read_text()
    assert "variant: official — " in md and "| GA (ours, official) |" in md
    cells = [
        c.strip() for c in next(line for line in md.splitlines() if line.startswith("| Walker")).strip("|").split("|")
    ]
    assert cells[5] == "**1.00 ± –**"
    # a variant without a run: one line, nothing written
    assert (
        run_main(
            main,
            ["--scale", "smoke", "--results", str(tmp_path), "--out", str(tmp_path / "none"), "--variant", "other"],
        )
        == 2
    )
    assert not (tmp_path / "none").exists()


def test_the_campaign_report_gives_each_method_variant_and_seed_its_own_row(tmp_path):
    """A plain (official) seed and a corrected seed are never averaged together: a (method, variant)'s
    mean is over that variant's finished seeds only."""
    from cuco_bench.reports.campaign import bodies
    from cuco_bench.reports.campaign import main as campaign_main
    from cuco_bench.reports.campaign_runs import read_runs

    cols = ["step", "env_steps", "wall_time", "generation", "best_score", "best_body", "scores"]
    for algo, seed, final in [("ga", 0, 10.0), ("ga+corrected", 0, 12.0), ("ga+corrected", 1, 14.0)]:
        campaign_run(
            tmp_path,
            algo,
            seed,
            cols,
            [[1, 24576000, 3600.0, 0, final, json.dumps([[3, 3]]), f"[{final}]"]],
            summary={"final_score": final, "best_body": [[3, 3]]},
        )
    campaign_run(tmp_path, "ga", 1, cols, [[1, 6144000, 3600.0, 0, 8.0, json.dumps([[3, 3]]), "[8.0]"]])
    campaign_run(
        tmp_path,
        "cuco+corrected",
        0,
        ["step", "env_steps", "wall_time", "stage", "size", "iteration", "eval_score", "best_score", "design"],
        [[1, 8192, 20.0, 1, 3, 1, 0.25, 0.25, json.dumps([[3, 4]])]],
    )
    runs = read_runs(tmp_path / "paper" / "pusher")
    assert {m: sorted(s) for m, s in runs.items()} == {"cuco+corrected": [0], "ga": [0, 1], "ga+corrected": [0, 1]}
    assert [t for t, _, _ in bodies(runs)][:2] == [
        "CuCo (corrected), seed 0, 3x3 stage (unfinished)",
        "GA (official), seed 0, best body",
    ]
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    out = tmp_path / "out"
    table = (out / "pusher.md").read_text()
    for line in [
        "| method | variant | seed | ours | how far | paper (Table 1) |",
        "| GA | official | 0 | 10.00 | finished: ",
        "| GA | official | 1 | unfinished (best so far 8.00)",
        "| GA | corrected | 0 | 12.00 | finished: ",
        "| GA | corrected | 1 | 14.00 | finished: ",
        "| GA | corrected | mean of 2 finished | 13.00 ± 1.00 | | 7.88 ± 1.30 |",
        "| CuCo | corrected | 0 | unfinished (3x3 stage, best so far 0.25) |",
        "corrected: cuco-bench's three corrections of the official code",
    ]:
        assert line in table, line
    assert "| GA | official | mean of" not in table and "mean of 3" not in table
    for name in ("pusher_best_so_far", "cuco_pusher_stages", "ga_pusher_generations", "pusher_bodies"):
        assert (out / f"{name}.png").stat().st_size > 0 and (out / f"{name}.pdf").exists(), name
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "plain"), "--variant", "official"]) == 0
    plain = (tmp_path / "plain" / "pusher.md").read_text()
    assert "| GA | official | 0 | 10.00 |" in plain and "| GA | corrected |" not in plain


def test_the_departure_table_puts_ours_and_all_official_beside_the_official_range(tmp_path, monkeypatch):
    """Ours for Pusher seed 0 from the study's own folder (not the main run), for seed 1 from the main run
    limited to 300 iterations; all-official from the plain runs; the official logs' min–max and mean."""
    import cuco_bench.reports.campaign as campaign
    from cuco_bench.reports import campaign_runs
    from cuco_bench.reports import departures as dep

    cols = ["step", "env_steps", "wall_time", "stage", "size", "iteration", "eval_score", "best_score"]

    def cuco(evals, last=300):
        return [[i, 8192 * i, 10.0 * i, 1, 3, i, evals.get(i, ""), ""] for i in range(1, last + 1)]

    campaign_run(tmp_path / "study", "cuco+corrected", 0, cols, cuco({50: 1.5, 300: 2.5}))
    campaign_run(tmp_path, "cuco+corrected", 0, cols, cuco({50: 9.9, 300: 9.9}))  # the main run: not used
    campaign_run(tmp_path, "cuco+corrected", 1, cols, cuco({50: 0.75, 300: 2.0, 350: 99.0}, last=400))
    campaign_run(tmp_path, "cuco", 0, cols, cuco({50: 0.5, 100: 0.25}, last=120))
    logs = tmp_path / "official.csv"
    logs.write_text(
        "# test\nseed,stage_size,iteration,env_steps,episodes,eval_score,train_score\n"
        "101,3,50,1,1,1.0,0\n103,3,50,1,1,3.0,0\n101,3,300,1,1,4.0,0\n103,3,300,1,1,6.0,0\n"
        "101,3,310,1,1,50.0,0\n101,5,50,1,1,70.0,0\n"
    )
    monkeypatch.setitem(campaign_runs.OFFICIAL_LOGS, "pusher", logs)
    study = dep.departures(tmp_path)
    assert max(study["pusher"]["seeds"][1]["ours"]["evals"]) == 300  # limited to 300 iterations
    assert study["pusher"]["official"][50] == (1.0, 3.0, 2.0, 2)
    assert campaign.main(["--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    table = (tmp_path / "out" / "departures.md").read_text()
    for line in [
        "| task | seed | iteration | ours (corrected) | all-official | official runs: min–max | official runs: mean |",
        "| Pusher | 0 | 50 | 1.50 | 0.50 | 1.00 – 3.00 | 2.00 |",
        "| Pusher | 0 | 100 | — | 0.25 | — | — |",
        "| Pusher | 0 | 300 | 2.50 | — | 4.00 – 6.00 | 5.00 |",
        "| Pusher | 1 | 50 | 0.75 | — | 1.00 – 3.00 | 2.00 |",
        "| Pusher | 1 | 300 | 2.00 | — | 4.00 – 6.00 | 5.00 |",
        "| Pusher | 1 | best so far (≤ 300) | 2.00 | — | 4.00 – 6.00 | 5.00 |",
        "| Pusher | 0 | best so far (≤ 300) | 2.50 | — | 4.00 – 6.00 | 5.00 |",  # all-official: at 120
        "| Walker | 0 | 50 | — | — |",
        f"Pusher seed 0: ours {tmp_path / 'study' / 'paper' / 'pusher' / 'cuco+corrected' / 'seed-0'}",
        f"Pusher seed 1: ours {tmp_path / 'paper' / 'pusher' / 'cuco+corrected' / 'seed-1'}",
    ]:
        assert line in table, line
    assert "9.90" not in table and "99.00" not in table
    assert (tmp_path / "out" / "departures.png").stat().st_size > 0
    assert "The departure study's own runs" in (tmp_path / "out" / "pusher.md").read_text()


def test_the_departure_study_adds_the_training_score_and_one_setting_at_a_time(tmp_path, monkeypatch):
    """The training score's mean over iterations 251-300 (ours, all-official, the official logs'), and
    all-official with one correction each (results=study-time-limit, study-tokens) in a table of their own,
    only where such a run exists."""
    from cuco_bench.reports import campaign_runs
    from cuco_bench.reports import departures as dep

    cols = ["step", "env_steps", "stage", "size", "iteration", "eval_score", "train_score"]

    def cuco(evals, train, last=300):
        return [[i, 8192 * i, 1, 3, i, evals.get(i, ""), train] for i in range(1, last + 1)]

    campaign_run(tmp_path, "cuco+corrected", 0, cols, cuco({300: 4.5}, 2.0), task="walker")
    campaign_run(tmp_path, "cuco", 0, cols, cuco({300: 3.0}, 1.0), task="walker")
    campaign_run(tmp_path / "study-tokens", "cuco", 0, cols, cuco({300: 4.0}, 1.5), task="walker")
    campaign_run(tmp_path / "study-time-limit", "cuco", 0, cols, cuco({100: 0.5}, 1.0, last=120), task="walker")
    campaign_run(tmp_path, "cuco+corrected", 1, cols, cuco({10: 3.0, 300: 2.0}, 1.5))  # Pusher seed 1's pair
    campaign_run(tmp_path, "cuco", 1, cols, cuco({300: 2.5}, 1.0))
    campaign_run(tmp_path, "cuco", 0, cols, cuco({100: 9.0}, 9.0, last=120))  # not at 300: no pair
    logs = tmp_path / "official.csv"
    logs.write_text(
        "seed,stage_size,iteration,env_steps,episodes,eval_score,train_score\n"
        "101,3,250,1,1,1.0,9.0\n101,3,260,1,1,1.0,2.0\n101,3,300,1,1,1.0,4.0\n103,3,300,1,1,1.0,5.0\n"
        "103,5,280,1,1,1.0,70.0\n"
    )
    monkeypatch.setitem(campaign_runs.OFFICIAL_LOGS, "walker", logs)
    study = dep.departures(tmp_path)
    table = dep.departures_table(study, tmp_path)
    assert "| Walker | 0 | training score, iterations 251–300 | 2.00 | 1.00 | 3.00 – 5.00 | 4.00 |" in table
    # the figure's training-score curves: ours at the iterations the official logs keep (every 10th)
    assert study["walker"]["seeds"][0]["ours"]["train_curve"] == {it: 2.0 for it in range(10, 301, 10)}
    assert study["walker"]["official_train_curve"] == {250: (9.0, 9.0, 9.0), 260: (2.0, 2.0, 2.0), 300: (4.0, 5.0, 4.5)}
    assert "| Pusher | 0 | training score, iterations 251–300 | — | — | " in table  # no run of ours there
    head, single = table.split("## One setting at a time")
    # ours − all-official over the pairs that both reached 300 (Walker 0: +1.50, Pusher 1: -0.50)
    assert "over the 2 (task, seed) pairs that have both reached iteration 300" in head
    assert "- evaluation at 300: +0.50 ± 1.00 (mean ± standard error), ours higher in 1 of 2" in head
    assert "- best so far (≤ 300): +1.00 ± 0.50 (mean ± standard error), ours higher in 2 of 2" in head
    assert "- training score, iterations 251–300: +0.75 ± 0.25 (mean ± standard error), ours higher in 2 of 2" in head
    assert (
        "| task | seed | iteration | all-official | time limit only | tokens and map only | ours (corrected) |"
        in single
    )
    assert (
        "| Walker | 0 | 300 | 3.00 | — | 4.00 | 4.50 |" in single
        and "| Walker | 0 | 100 | — | 0.50 | — | — |" in single
    )
    assert "| Walker | 0 | training score, iterations 251–300 | 1.00 | — | 1.50 | 2.00 |" in single  # not at 300 yet: —
    assert "Pusher" not in single.split("How far")[0]
    # no single-setting run at all: no such table
    import shutil

    shutil.rmtree(tmp_path / "study-tokens"), shutil.rmtree(tmp_path / "study-time-limit")
    assert "One setting at a time" not in dep.departures_table(dep.departures(tmp_path), tmp_path)


def settings_run(root, task, algo, seed, score, overrides=None, drop=()):
    """A finished run whose config.json is the runner's own (``job_config``), made with ``overrides``
    (--set) and without the settings in ``drop``; its directory."""
    from cuco_bench.jobs import Job, job_config

    d = root / "smoke" / task / algo / f"seed-{seed}"
    d.mkdir(parents=True)
    cfg = job_config(Job(task, algo, seed, scale="smoke", results=str(root), overrides=dict(overrides or {})))
    for k in drop:
        del cfg["algo_config"][k]
    (d / "config.json").write_text(json.dumps(cfg))
    (d / "summary.json").write_text(json.dumps({"status": "finished", "final_score": score, "best_body": [[3]]}))
    return d


def test_reports_mark_the_runs_of_settings_other_than_the_defaults(tmp_path, monkeypatch):
    from cuco_bench.reports import normalisation
    from cuco_bench.reports.aggregate import main as aggregate_main

    record = tmp_path / "random_search.json"  # smoke's references for the aggregate: random search's scores
    record.write_text(
        json.dumps({"scales": {"smoke": {t: {"mean": 0.0, "runs": {"0": 0.0}} for t in ("walker", "pusher")}}})
    )
    monkeypatch.setattr(normalisation, "RECORD", record)
    from cuco_bench.reports.figures import read_results, report_parser, settings_note

    settings_run(tmp_path, "walker", "ga", 0, 1.0)
    settings_run(tmp_path, "walker", "ga", 1, 2.0, {"pop_size": 4})  # marked
    settings_run(tmp_path, "walker", "bo", 0, 1.2)
    settings_run(tmp_path, "walker", "cuco+corrected", 0, 3.0)  # a variant: its own presets, not marked
    settings_run(tmp_path, "pusher", "cuco", 0, 2.5, {"lr": 0.001, "epochs": 3})  # marked
    runs = load_runs(tmp_path / "smoke").set_index("algo")
    assert runs.loc["bo", "settings"] == "" and runs.loc["cuco+corrected", "settings"] == ""
    assert runs.loc["cuco", "settings"] == "epochs=3 lr=0.001" and runs["settings_checked"].all()
    lacking = settings_run(tmp_path / "lacking", "walker", "bo", 0, 1.2, drop=("pop_size",))
    assert not load_runs(lacking)["settings_checked"].any()  # a record without one of BO's settings
    out = tmp_path / "out"
    assert main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(out)]) == 0
    md, tex = (out / "table1.md").read_text(), (out / "table1.tex").read_text()
    walker = next(line for line in md.splitlines() if line.startswith("| Walker"))
    cells = [c.strip() for c in walker.strip("|").split("|")]
    assert cells[5] == "**1.50 ± 0.50**⁵" and cells[9] == "1.20 ± –"  # GA's mean holds seed 1's pop_size=4
    assert (
        "⁵ includes runs made with settings other than the scale's defaults (--set): Walker GA seed 1 "
        "(pop_size=4); Pusher CuCo seed 0 (epochs=3 lr=0.001). --defaults-only leaves them out." in md
    )
    assert r"\textbf{1.50 $\pm$ 0.50}$^5$" in tex and "% $^5$: runs with settings other than" in tex
    assert main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(out), "--defaults-only"]) == 0
    md = (out / "table1.md").read_text()
    walker = next(line for line in md.splitlines() if line.startswith("| Walker"))
    assert [c.strip() for c in walker.strip("|").split("|")][5] == "1.00 ± –" and "⁵" not in md
    assert (
        "Left out (--defaults-only): 2 runs with settings other than the scale's defaults: Pusher CuCo seed 0 "
        "(epochs=3 lr=0.001); Walker GA seed 1 (pop_size=4)." in md
    )
    a = report_parser("x").parse_args(["--scale", "smoke", "--results", str(tmp_path)])
    prog_note = settings_note(read_results(a, load_runs))
    assert prog_note.startswith("Includes 2 runs with settings other than the scale's defaults")
    assert aggregate_main(["--scale", "smoke", "--results", str(tmp_path), "--out", str(out)]) == 0
    assert prog_note in (out / "aggregate.md").read_text()


def test_the_campaign_report_marks_a_run_of_other_settings(tmp_path):
    from cuco_bench.reports.campaign import main as campaign_main
    from cuco_bench.reports.campaign_runs import read_runs

    from cuco_bench.jobs import Job, job_config

    ga_cols = ["step", "env_steps", "wall_time", "generation", "best_score", "best_body", "scores"]
    for seed, final, sets in [(0, 12.0, {}), (1, 10.0, {"pop_size": 4})]:
        d = campaign_run(
            tmp_path,
            "ga",
            seed,
            ga_cols,
            [[1, 24576000, 3600.0, 0, final, json.dumps([[3, 3]]), f"[{final}]"]],
            summary={"final_score": final, "best_body": [[3, 3]]},
        )
        (d / "config.json").write_text(
            json.dumps(job_config(Job("pusher", "ga", seed, scale="paper", results=str(tmp_path), overrides=sets)))
        )
    root = tmp_path / "paper" / "pusher"
    assert [r["settings"] for r in read_runs(root)["ga"].values()] == ["", "pop_size=4"]
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    table = (tmp_path / "out" / "pusher.md").read_text()
    assert "| GA | official | 1 | 10.00 ⁵ | finished: " in table and "| GA | official | 0 | 12.00 | finished" in table
    assert (
        "⁵ a run made with settings other than the scale's defaults (--set), in its mean too: GA (official), "
        "seed 1: pop_size=4. --defaults-only leaves them out." in table
    )
    assert campaign_main(["--results", str(tmp_path), "--out", str(tmp_path / "d"), "--defaults-only"]) == 0
    table = (tmp_path / "d" / "pusher.md").read_text()
    assert "| GA | official | 1 |" not in table and "⁵" not in table


def test_load_progress_gives_the_best_score_over_the_whole_run(tmp_path):
    """CuCo's best_score is its stage's best: it falls at a stage change (0.0354 -> 0.0064, as in a
    campaign run); best_score_run, derived on reading, never falls. The files are not changed."""
    from cuco_bench.results import load_progress

    d = tmp_path / "smoke" / "walker" / "cuco" / "seed-0"
    d.mkdir(parents=True)
    (d / "config.json").write_text(
        json.dumps({"task": "walker", "algo": "cuco", "seed": 0, "scale": "smoke", "budget": 4})
    )
    text = "step,env_steps,stage,best_score\n1,1,1,\n2,2,1,0.0354\n3,3,2,0.0064\n4,4,2,0.05\n"
    (d / "progress.csv").write_text(text)
    prog = load_progress(tmp_path / "smoke")
    assert prog["best_score"].tolist()[1:] == [0.0354, 0.0064, 0.05]
    assert prog["best_score_run"].tolist()[1:] == [0.0354, 0.0354, 0.05]
    assert (d / "progress.csv").read_text() == text


def test_before_after_sets_each_changed_cell_of_one_variant_beside_the_others(tmp_path):
    """The rerun's table: a method's cell before (corrected-v0) and after (corrected), the change of the
    means, an unfinished rerun counted but not averaged, the paper's cell; other methods left out."""
    from cuco_bench.reports.before_after import main as before_after

    fake_run(tmp_path, "walker", "bo+corrected-v0", 0, 1.0)
    fake_run(tmp_path, "walker", "bo+corrected-v0", 1, 2.0)
    fake_run(tmp_path, "walker", "bo+corrected", 0, 4.0)
    fake_run(tmp_path, "walker", "bo+corrected", 1)  # still running
    fake_run(tmp_path, "pusher", "cuco-nat+corrected-v0", 0, 0.5)
    fake_run(tmp_path, "walker", "ga+corrected", 0, 9.0)  # not a changed method
    out = tmp_path / "out"
    assert before_after(["--scale", "smoke", "--results", str(tmp_path), "--out", str(out)]) == 0
    md = (out / "before_after.md").read_text()
    assert "| Walker | BO | 1.50 ± 0.50 (n=2) | 4.00 (n=1, 1 unfinished) | +2.50 | 9.38 ± 1.13 |" in md
    assert "| Pusher | CuCo-NAT | 0.50 (n=1) | — | — | — |" in md
    assert "GA" not in md.split("| task |")[1]
    assert run_main(before_after, ["--scale", "smoke", "--results", str(tmp_path), "--methods", "bogus"]) == 2


def test_ga_pairs_set_each_first_robot_trained_both_ways_side_by_side(tmp_path):
    """departures.md's GA section: robot i of ga (a cut as a terminal) beside robot i of ga+corrected
    (bootstrapped), from the first progress row's scores, or, while the official generation still
    trains, from its mid-step checkpoint; the mean difference and how many are higher."""
    from cuco_bench.reports.departures import ga_pairs, ga_pairs_table

    from cuco_bench.store import RunDir

    cols = ["step", "env_steps", "scores", "generation"]
    campaign_run(tmp_path, "ga+corrected", 0, cols, [[1, 100, "[8.5, 3.5, 4.0]", 0]])
    assert "No pair yet (official: not started; corrected: 3 trained)." in ga_pairs_table(ga_pairs(tmp_path))
    official = tmp_path / "paper" / "pusher" / "ga" / "seed-0"
    official.mkdir(parents=True)
    RunDir(official).save_checkpoint(
        0, {"step": 0, "partial": {"maps": [["key", [{"fitness": 8.0}, {"fitness": 4.0}]]]}}, run_id="run"
    )
    md = ga_pairs_table(ga_pairs(tmp_path))
    assert "| 0 | 8.00 | 8.50 | +0.50 |" in md and "| 1 | 4.00 | 3.50 | -0.50 |" in md and "| 2 |" not in md
    assert "2 pairs (the official generation still trains): bootstrap − terminal +0.00 ± 0.50" in md
    assert "bootstrap higher in 1 of 2; best robot: terminal 8.00, bootstrap 8.50." in md
    # the generation done: its progress row decides
    (official / "progress.csv").write_text('step,env_steps,scores\n1,100,"[8.0, 4.0, 5.0]"\n')
    md = ga_pairs_table(ga_pairs(tmp_path))
    assert "| 2 | 5.00 | 4.00 | -1.00 |" in md and "3 pairs: " in md


def test_the_departure_study_says_how_many_built_designs_had_an_empty_cell(tmp_path):
    """The share of built designs with an empty cell (where the official token order and map differ from
    ours), per third of the 300 iterations, from the rows that record it (the column is newer than
    some runs: a run that lacks it says nothing)."""
    from cuco_bench.reports import campaign_runs
    from cuco_bench.reports import departures as dep

    cols = ["step", "env_steps", "stage", "size", "iteration", "eval_score", "empty_cell_designs"]
    rows = [
        [i, 8192 * i, 1, 3, i, 1.0 if i % 10 == 0 else "", "" if i <= 50 else (0.5 if i <= 100 else 0.0)]
        for i in range(1, 251)
    ]
    campaign_run(tmp_path, "cuco+corrected", 0, cols, rows, task="walker")
    campaign_run(tmp_path, "cuco", 0, cols[:-1], [r[:-1] for r in rows], task="walker")
    run = campaign_runs.read_run(tmp_path / "paper" / "walker" / "cuco+corrected" / "seed-0")
    assert dep.empty_cell_shares(run) == ([0.5, 0.0, 0.0], 200)
    table = dep.departures_table(dep.departures(tmp_path, tasks=("walker",)), tmp_path)
    ours, plain = table.split("- Walker seed 0: ours ")[1].split("\n")[0].split("; all-official ")
    assert (
        "250 of its 3x3 stage's first 300 iterations, last evaluation at 250 (unfinished); built designs with "
        "an empty cell: 0.50 / 0.00 / 0.00 over iterations 1–100 / 101–200 / 201–300 (recorded at 200 iterations)"
    ) in ours
    assert "empty cell" not in plain


def test_the_pre_registered_cuco_decision_applies_its_rule():
    """The rule of docs/validation.md: a two-sided Mann-Whitney U per task, Stouffer's combination over
    the tasks, a variant reproduces at p >= 0.05; cuco stays the default when it reproduces, the
    corrected settings become it when only they do, and nothing is decided while a run is missing."""
    from cuco_bench.reports.decision import decide

    official = {
        "walker": {101: 3.1, 103: 3.2, 105: 2.4, 107: 2.5, 109: 3.9},
        "pusher": {101: 3.0, 103: 1.9, 105: 2.7, 107: 1.6},
    }
    inside = {"walker": {0: 2.6, 1: 3.0, 2: 3.3, 3: 3.5}, "pusher": {0: 1.8, 1: 2.2, 2: 2.5, 3: 2.8, 4: 2.0}}
    below = {"walker": {s: 1.0 + s / 10 for s in range(4)}, "pusher": {s: 0.5 + s / 10 for s in range(5)}}
    d = decide({t: {"cuco": below[t], "cuco+corrected": inside[t]} for t in official}, official)
    # every one of 4 (5) below every one of 5 (4) official values: U = 0, exact p = 2 / C(9, 4) = 2/126
    assert d["tests"]["cuco"]["walker"] == (0.0, pytest.approx(2 / 126))
    assert d["tests"]["cuco"]["pusher"] == (0.0, pytest.approx(2 / 126))
    assert d["combined"]["cuco"] < 0.002 and d["combined"]["cuco+corrected"] > 0.5
    assert d["reproduces"] == {"cuco": False, "cuco+corrected": True} and "becomes" in d["default"]
    d = decide({t: {"cuco": inside[t], "cuco+corrected": below[t]} for t in official}, official)
    assert d["reproduces"]["cuco"] and "stays the default" in d["default"]
    d = decide({t: {"cuco": below[t], "cuco+corrected": below[t]} for t in official}, official)
    assert not any(d["reproduces"].values()) and "Neither" in d["default"]
    gap = {t: {"cuco": dict(inside[t]), "cuco+corrected": dict(inside[t])} for t in official}
    gap["pusher"]["cuco"][4] = None
    d = decide(gap, official)
    assert d["missing"] == [("pusher", "cuco", 4)] and d["default"] is None and not d["tests"]


def test_the_written_cuco_decision_is_what_the_committed_runs_give():
    """docs/validation.md's pre-registered table and decision are the script's output on the committed
    run folders, every run of the rule has reached iteration 300, and the README states the outcome."""
    from cuco_bench.reports.decision import decide, decision_table, official_values, run_values

    root = Path(__file__).resolve().parents[1]
    ours, official = run_values(root / "campaign"), official_values()
    d = decide(ours, official)
    assert not d["missing"], d["missing"]
    assert decision_table(ours, official, "campaign") in (root / "docs" / "validation.md").read_text()
    readme = (root / "README.md").read_text()
    assert all(f"p = {d['combined'][v]:.3f}" in readme for v in d["combined"])


def test_table1_over_a_suite_has_a_row_per_task_and_no_paper_numbers_off_the_papers_eight(tmp_path, capsys):
    fake_run(tmp_path, "walker", "ga", 0, 1.5)
    fake_run(tmp_path, "carrier", "ga", 0, 2.5)
    out = tmp_path / "out"
    argv = ["--scale", "smoke", "--results", str(tmp_path), "--out", str(out), "--tasks", "suite:evogym"]
    assert run_main(main, argv) == 0
    assert not (out / "table1.md").exists()  # the paper's table is not overwritten by another list's
    md = (out / "table1-evogym.md").read_text()
    table = md.split("Ranking per task")[0].splitlines()
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table if line.startswith("| ")}
    assert "Carrier-v0" in rows and "Walker" in rows and len(rows) - 1 == 32  # less the head
    assert "2.50 ± –" in rows["Carrier-v0"] and "none" in rows["Carrier-v0"] and "10.46" not in rows["Carrier-v0"]
    assert "10.46 ± 0.01" in rows["Walker"]  # the paper's number stays on its own task
    assert 'Paper "none": the paper reports no number for Pusher-v1' in md
    listed = md.split('Paper "none"')[1].split(" (Table 1")[0].split(": the paper reports no number for ")[1]
    assert len(listed.split(", ")) == 24 and not {"Walker", "Pusher", "Walker-v0"} & set(listed.split(", "))
    assert run_main(main, argv[:-1] + ["suite:nope"]) == 2
    assert "unknown suite 'suite:nope'; valid suites: suite:paper, suite:evogym" in capsys.readouterr().err
