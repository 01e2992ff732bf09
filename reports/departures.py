"""The departure study (issue 26; docs/validation.md): CuCo's deterministic evaluation and training score
over the first 300 iterations of the 3x3 stage on Walker and Pusher, seeds 0 and 1, ours
(``cuco+corrected``) against all-official (``cuco``) beside the official runs' range from their logs;
all-official with one correction at a time (:data:`SINGLE_SETTINGS`); and GA's time-limit rule robot by
robot (``ga`` against ``ga+corrected``, Pusher seed 0's first generation). ``python -m
reports.campaign`` (``make campaign-report``) writes them as ``published/paper/departures.md`` and
``departures.png``.
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path

from cuco_bench.store import RunDir

from .campaign_runs import (
    OFFICIAL_LOG_EVERY,
    OFFICIAL_LOGS,
    SOURCES,
    STUDY,
    as_number,
    as_numbers,
    evaluations_of,
    fmt_number,
    official_runs,
    official_train_range,
    official_train_window,
    read_run,
    run_colour,
    run_state,
    stage_rows,
    train_curve,
    train_window,
)
from .figures import save_figure
from .paper import TASK_NAMES, variant_caption, variant_note

DEPARTURE_TASKS = ("walker", "pusher")
DEPARTURE_SEEDS = (0, 1)
DEPARTURE_ITERATIONS = 300
DEPARTURE_EVERY = 50  # the table's rows
OURS, ALL_OFFICIAL = "cuco+corrected", "cuco"
# (task, seed) whose "ours" is the study's own run: Pusher seed 0's main run began under an older code,
# so the study runs its first 300 iterations anew; the others are the main runs' first 300 iterations
STUDY_OURS = {("pusher", 0)}
# the training score's window for the study's table: the mean over these iterations of each run's training
# score (ours: the last 20 training episodes' mean return at each iteration; the official logs': the last 10)
TRAIN_WINDOW = (251, 300)
# one setting at a time (all-official with one correction), each in its own results folder under the
# campaign's: label -> (folder, the settings it changes)
SINGLE_SETTINGS = {
    "time limit only": ("study-time-limit", "time_limit=bootstrap"),
    "tokens and map only": ("study-tokens", "token_order=grid action_map=own_cell"),
}


def departure_sources(results, task: str, seed: int) -> dict:
    """ "ours" and "all-official": the run directory each comes from (ours from the study's own folder
    for :data:`STUDY_OURS`, from the main run otherwise)."""
    results = Path(results)
    ours_root = results / STUDY if (task, seed) in STUDY_OURS else results
    return {
        "ours": ours_root / "paper" / task / OURS / f"seed-{seed}",
        "all-official": results / "paper" / task / ALL_OFFICIAL / f"seed-{seed}",
    }


def first_stage_evaluations(run: dict | None, limit: int = DEPARTURE_ITERATIONS) -> dict:
    """iteration -> deterministic evaluation of a CuCo run's 3x3 stage, iterations <= ``limit``."""
    if run is None:
        return {}
    return {it: score for size, it, score, _ in evaluations_of(run) if size == 3 and it <= limit}


def official_range(logs: dict, limit: int = DEPARTURE_ITERATIONS) -> dict:
    """iteration -> (min, max, mean, number of seeds) of the official runs' 3x3 evaluations (``logs``:
    :func:`official_runs`), iterations <= ``limit``."""
    at: dict = {}
    for stages in logs.values():
        for it, score, _ in stages.get(3, []):
            if it <= limit:
                at.setdefault(it, []).append(score)
    return {it: (min(v), max(v), statistics.mean(v), len(v)) for it, v in sorted(at.items())}


def departures(results, tasks=DEPARTURE_TASKS, seeds=DEPARTURE_SEEDS, logs=None) -> dict:
    """task -> {"official": :func:`official_range`, "official_seeds": [...], "official_bests": each
    official seed's best 3x3 evaluation up to the study's last iteration, "source": ...,
    "seeds": {seed: {"ours"/"all-official": {"path", "run", "evals"}}}}; ``logs``: task -> the
    official log file (default :data:`OFFICIAL_LOGS`)."""
    logs = OFFICIAL_LOGS if logs is None else logs
    out = {}
    for task in tasks:
        official = official_runs(logs[task]) if task in logs and Path(logs[task]).exists() else {}
        per_seed = {}
        for seed in seeds:
            per_seed[seed] = {}
            sources = departure_sources(results, task, seed)
            sources.update(
                {
                    label: Path(results) / folder / "paper" / task / ALL_OFFICIAL / f"seed-{seed}"
                    for label, (folder, _) in SINGLE_SETTINGS.items()
                }
            )
            for who, path in sources.items():
                run = read_run(path) if path.is_dir() else None
                per_seed[seed][who] = {
                    "path": path,
                    "run": run,
                    "evals": first_stage_evaluations(run),
                    "train": train_window(run, TRAIN_WINDOW),
                    "train_curve": train_curve(run, DEPARTURE_ITERATIONS),
                }
        bests = [
            max(v for it, v, _ in st[3] if it <= DEPARTURE_ITERATIONS)
            for st in official.values()
            if any(it <= DEPARTURE_ITERATIONS for it, _, _ in st.get(3, []))
        ]
        have = task in logs and Path(logs[task]).exists()
        train = official_train_window(logs[task], TRAIN_WINDOW) if have else {}
        curve = official_train_range(logs[task], DEPARTURE_ITERATIONS) if have else {}
        out[task] = {
            "official": official_range(official),
            "official_seeds": sorted(official),
            "official_train": train,
            "official_train_curve": curve,
            "official_bests": bests,
            "source": SOURCES.get(task, ""),
            "seeds": per_seed,
        }
    return out


def empty_cell_shares(run: dict | None, thirds: int = 3, size: int = 3) -> tuple[list, int]:
    """The mean of a CuCo run's ``empty_cell_designs`` (the share of an iteration's built designs with an
    empty cell: the bodies where the official token order and action map differ from ours) over each
    third of the study's iterations of stage ``size`` (None where no row records it: the column dates
    from 2026-12-18), and the number of iterations that record it."""
    span = DEPARTURE_ITERATIONS // thirds
    parts: list = [[] for _ in range(thirds)]
    for s, it, r in stage_rows(run) if run else ():
        v = as_number(r.get("empty_cell_designs"))
        if s == size and 1 <= it <= DEPARTURE_ITERATIONS and not math.isnan(v):
            parts[(it - 1) // span].append(v)
    return [statistics.mean(p) if p else None for p in parts], sum(map(len, parts))


def _far(entry: dict) -> str:
    run = entry["run"]
    if run is None:
        return "not started"
    evals = entry["evals"]
    last = max(evals) if evals else None
    n = len([r for r in run["rows"] if int(as_number(r.get("size"))) == 3])
    shares, recorded = empty_cell_shares(run)
    span = DEPARTURE_ITERATIONS // len(shares)
    empty = (
        ""
        if not recorded
        else "; built designs with an empty cell: "
        + " / ".join(fmt_number(v) for v in shares)
        + " over iterations "
        + " / ".join(f"{i * span + 1}–{(i + 1) * span}" for i in range(len(shares)))
        + f" (recorded at {recorded} iterations)"
    )
    return (
        f"{min(n, DEPARTURE_ITERATIONS)} of its 3x3 stage's first {DEPARTURE_ITERATIONS} iterations"
        + (f", last evaluation at {last}" if last else ", no evaluation yet")
        + ("" if run["summary"] or n >= DEPARTURE_ITERATIONS else f" ({run_state(run)})")
        + empty
    )


def departures_table(study: dict, results="<results>") -> str:
    """``study``: :func:`departures`. A row every :data:`DEPARTURE_EVERY` iterations per task and seed,
    and each one's best evaluation over the iterations so far."""
    results = str(results)
    lines = [
        "# The departure study: CuCo's 3x3 stage, ours against all-official",
        "",
        f"CuCo's deterministic evaluation (every 10 iterations) over the first {DEPARTURE_ITERATIONS} iterations "
        "of the 3x3 stage at paper scale (Table 2's settings): **ours** "
        f"(`{OURS}`, {variant_caption('corrected')}) against **all-official** (`{ALL_OFFICIAL}`, "
        f"{variant_caption('official')}), beside the official runs' logs: their min–max and mean over "
        "the official seeds at each iteration (the official logs' iteration i is their evaluation after update "
        "i + 1, their row 0 having 8,192 env steps, ours after update i: a one-update offset left as it is). "
        "The same seed gives both of ours the same random draws.",
        "",
        "Where each comes from: "
        + "; ".join(
            f"{TASK_NAMES[t]} seed {s}: ours {departure_sources(results, t, s)['ours']}"
            for t in study
            for s in study[t]["seeds"]
        )
        + f"; all-official: {results}/paper/<task>/{ALL_OFFICIAL}/seed-<n> (each limited to iterations "
        f"<= {DEPARTURE_ITERATIONS}). Pusher seed 0's ours is the study's own run: the main run's first "
        "iterations were made by an older code.",
        "",
    ]
    for task, d in study.items():
        seeds = ", ".join(map(str, d["official_seeds"])) or "none"
        lines.append(
            f"- {TASK_NAMES[task]}: the official runs' logs: seeds {seeds} ({d['source']}; "
            f"reports/data/official_cuco_{task}.csv)"
        )
    lines += [
        "",
        "| task | seed | iteration | ours (corrected) | all-official | official runs: min–max | official runs: mean |",
        "|---|---|---|---|---|---|---|",
    ]
    for task, d in study.items():
        off = d["official"]
        for seed, who in d["seeds"].items():
            ours, plain = who["ours"]["evals"], who["all-official"]["evals"]
            for it in range(DEPARTURE_EVERY, DEPARTURE_ITERATIONS + 1, DEPARTURE_EVERY):
                lo, hi, mean, _ = off.get(it, (None, None, None, 0))
                span = "—" if lo is None else f"{lo:.2f} – {hi:.2f}"
                lines.append(
                    f"| {TASK_NAMES[task]} | {seed} | {it} | {fmt_number(ours.get(it))} | {fmt_number(plain.get(it))} | "
                    f"{span} | {fmt_number(mean)} |"
                )
            # a best so far only once the run has reached the window's end: a running one's would read as final
            bests = [max(v.values()) if v and max(v) >= DEPARTURE_ITERATIONS else None for v in (ours, plain)]
            per_official = d["official_bests"]
            span = f"{min(per_official):.2f} – {max(per_official):.2f}" if per_official else "—"
            mean = statistics.mean(per_official) if per_official else None
            lines.append(
                f"| {TASK_NAMES[task]} | {seed} | best so far (≤ {DEPARTURE_ITERATIONS}) | {fmt_number(bests[0])} | "
                f"{fmt_number(bests[1])} | {span} | {fmt_number(mean)} |"
            )
            tr = list(d["official_train"].values())
            span = f"{min(tr):.2f} – {max(tr):.2f}" if tr else "—"
            lines.append(
                f"| {TASK_NAMES[task]} | {seed} | training score, iterations {TRAIN_WINDOW[0]}–{TRAIN_WINDOW[1]} | "
                f"{fmt_number(who['ours']['train'])} | {fmt_number(who['all-official']['train'])} | {span} | "
                f"{fmt_number(statistics.mean(tr) if tr else None)} |"
            )
    lines += pair_summary(study)
    lines += ["", "How far each of ours got:", ""]
    for task, d in study.items():
        for seed, who in d["seeds"].items():
            lines.append(
                f"- {TASK_NAMES[task]} seed {seed}: ours {_far(who['ours'])}; all-official {_far(who['all-official'])}"
            )
    lines += [
        "",
        "— : no evaluation there (not reached yet, or the run has not started). Training score: the mean "
        "over those iterations of each iteration's training score (ours: the mean return of the last 20 "
        "training episodes; the official logs': of the last 10), steadier than one deterministic evaluation.",
    ]
    return "\n".join(lines) + "\n" + single_settings_table(study, results)


def _paired(diffs: list, higher: str) -> str:
    """Paired differences' mean ± standard error and in how many ``higher`` is above, as the reports say it."""
    n = len(diffs)
    se = statistics.stdev(diffs) / math.sqrt(n) if n > 1 else math.nan
    return (
        f"{statistics.mean(diffs):+.2f} ± {fmt_number(se)} (mean ± standard error), {higher} higher in "
        f"{sum(d > 0 for d in diffs)} of {n}"
    )


def pair_summary(study: dict) -> list[str]:
    """Ours − all-official over the (task, seed) pairs where both have reached iteration
    :data:`DEPARTURE_ITERATIONS`: at that evaluation, best so far, and training score."""
    done = [
        who
        for d in study.values()
        for who in d["seeds"].values()
        if all(who[k]["evals"] and max(who[k]["evals"]) >= DEPARTURE_ITERATIONS for k in ("ours", "all-official"))
    ]
    if not done:
        return []
    it = DEPARTURE_ITERATIONS
    measures = {
        f"evaluation at {it}": lambda e: e["evals"][it],
        f"best so far (≤ {it})": lambda e: max(e["evals"].values()),
        f"training score, iterations {TRAIN_WINDOW[0]}–{TRAIN_WINDOW[1]}": lambda e: e["train"],
    }
    lines = [
        "",
        f"Ours − all-official over the {len(done)} (task, seed) pairs that have both reached iteration {it} "
        "(the standard error over the pairs):",
        "",
    ]
    for name, get in measures.items():
        diffs = [
            get(w["ours"]) - get(w["all-official"])
            for w in done
            if get(w["ours"]) is not None and get(w["all-official"]) is not None
        ]
        if diffs:
            lines.append(f"- {name}: {_paired(diffs, 'ours')}")
    return lines


def single_settings_table(study: dict, results="<results>") -> str:
    """All-official with one correction at a time (:data:`SINGLE_SETTINGS`) beside all-official and
    ours, for the (task, seed) pairs that have such a run; "" when none has."""
    labels = list(SINGLE_SETTINGS)
    pairs = [
        (t, s, who)
        for t, d in study.items()
        for s, who in d["seeds"].items()
        if any(who[label]["run"] is not None for label in labels)
    ]
    if not pairs:
        return ""
    lines = [
        "",
        "## One setting at a time",
        "",
        "All-official with one of our corrections: "
        + "; ".join(
            f"**{label}** (`{ALL_OFFICIAL}` with `{sets}`, {results}/{folder}/paper/<task>/{ALL_OFFICIAL}/seed-<n>)"
            for label, (folder, sets) in SINGLE_SETTINGS.items()
        )
        + ".",
        "",
        "| task | seed | iteration | all-official | " + " | ".join(labels) + " | ours (corrected) |",
        "|---|---|---|---|" + "---|" * len(labels) + "---|",
    ]
    for task, seed, who in pairs:
        order = ["all-official", *labels, "ours"]
        for it in range(DEPARTURE_EVERY, DEPARTURE_ITERATIONS + 1, DEPARTURE_EVERY):
            lines.append(
                f"| {TASK_NAMES[task]} | {seed} | {it} | "
                + " | ".join(fmt_number(who[k]["evals"].get(it)) for k in order)
                + " |"
            )
        lines.append(
            f"| {TASK_NAMES[task]} | {seed} | training score, iterations {TRAIN_WINDOW[0]}–{TRAIN_WINDOW[1]} | "
            + " | ".join(fmt_number(who[k]["train"]) for k in order)
            + " |"
        )
    lines += [
        "",
        "How far each got: "
        + "; ".join(f"{TASK_NAMES[t]} seed {s} {label}: {_far(who[label])}" for t, s, who in pairs for label in labels)
        + ".",
    ]
    return "\n".join(lines) + "\n"


def ga_first_generation(path) -> tuple[list, bool]:
    """A GA run's first generation, each robot's fitness in the order they were drawn, and whether the
    generation is complete: its first progress row's ``scores``, or, while that generation still runs,
    the trainings its latest mid-step checkpoint holds (read with ``weights_only=True``)."""
    rd = RunDir(path)
    rows = rd.read_progress()
    if rows:
        return as_numbers(rows[0].get("scores")), True
    if not rd.path.is_dir():
        return [], False
    payload = rd.load_latest_checkpoint(warn=lambda m: None)
    maps = ((payload or {}).get("partial") or {}).get("maps") or []
    return ([float(r["fitness"]) for r in maps[0][1]] if maps else []), False


def ga_pairs(results, seed: int = 0, task: str = "pusher") -> dict:
    """GA's first generation under both time-limit rules: the same seed draws the same robots and PPO
    seeds, so robot i of ``ga`` (a cut is a terminal, the official) pairs with robot i of
    ``ga+corrected`` (bootstrapped). {"official", "corrected": fitness lists, "complete": {...}}."""
    root = Path(results) / "paper" / task
    out = {"official": [], "corrected": [], "complete": {}}
    for who, name in (("official", "ga"), ("corrected", "ga+corrected")):
        out[who], out["complete"][who] = ga_first_generation(root / name / f"seed-{seed}")
    return out


def ga_pairs_table(pairs: dict, seed: int = 0) -> str:
    """The pairs of :func:`ga_pairs` as a table, with the mean difference and its standard error."""
    off, cor = pairs["official"], pairs["corrected"]
    n = min(len(off), len(cor))
    lines = [
        "",
        f"## GA's time-limit rule, robot by robot (Pusher seed {seed}, first generation)",
        "",
        "The same seed draws the same 12 first robots and their PPO seeds in `ga` and `ga+corrected`, so "
        "each robot is trained twice by EvoGym's PPO at paper scale (1001 updates), once with a time-limit "
        "cut as a terminal (the official, `ga`) and once bootstrapped (`ga+corrected`). The two may have "
        "run on different machines (`machines.jsonl` says where each part of a run ran)"
        + (
            ": `ga+corrected` seed 0 ran before the file existed, and its robot 0, retrained by the same "
            "code on another machine, reached 8.635 against the 8.526 it had recorded, a measure of what a "
            "machine alone moves a robot's fitness."
            if seed == 0
            else "."
        ),
        "",
    ]
    if not n:
        state = "not started" if not off else f"{len(off)} trained"
        return "\n".join(lines + [f"No pair yet (official: {state}; corrected: {len(cor)} trained)."]) + "\n"
    lines += ["| robot | terminal (official) | bootstrap (corrected) | bootstrap − terminal |", "|---|---|---|---|"]
    diffs = [cor[i] - off[i] for i in range(n)]
    lines += [f"| {i} | {off[i]:.2f} | {cor[i]:.2f} | {diffs[i]:+.2f} |" for i in range(n)]
    lines += [
        "",
        f"{n} pairs{'' if pairs['complete'].get('official') else ' (the official generation still trains)'}: "
        f"bootstrap − terminal {_paired(diffs, 'bootstrap')}; best robot: terminal "
        f"{max(off[:n]):.2f}, bootstrap {max(cor[:n]):.2f}.",
    ]
    return "\n".join(lines) + "\n"


def draw_departures(study: dict, out):
    """A column per task: the deterministic evaluation (top) and the training score (bottom, at the
    iterations the official logs keep it), our lines per seed (ours solid, all-official dashed), the
    official runs' range as a shaded band and their mean as a grey line."""
    import matplotlib.pyplot as plt  # (import cost: reports.decision, a text report, imports this module)

    fig, axes = plt.subplots(2, len(study), figsize=(6.2 * len(study), 8.0), squeeze=False, sharex=True)
    for col, (task, d) in enumerate(study.items()):
        for ax, band, key in (
            (axes[0][col], d["official"], "evals"),
            (axes[1][col], d["official_train_curve"], "train_curve"),
        ):
            if band:
                its = list(band)
                ax.fill_between(
                    its,
                    [band[i][0] for i in its],
                    [band[i][1] for i in its],
                    color="0.8",
                    alpha=0.7,
                    label=f"official runs' logs: min–max ({len(d['official_seeds'])} seeds)",
                )
                ax.plot(its, [band[i][2] for i in its], color="0.45", lw=1.0, label="official runs' logs: mean")
            drawn = False
            for i, (seed, who) in enumerate(d["seeds"].items()):
                for name, ls, what in (
                    ("ours", "-", f"ours ({OURS})"),
                    ("all-official", "--", f"all-official ({ALL_OFFICIAL})"),
                ):
                    curve = who[name][key]
                    if curve:
                        drawn = True
                        ax.plot(
                            list(curve),
                            list(curve.values()),
                            color=run_colour(i),
                            ls=ls,
                            lw=1.5,
                            label=f"{what}, seed {seed}",
                        )
            if not drawn:
                ax.text(0.5, 0.5, "no run of ours yet", ha="center", va="center", transform=ax.transAxes)
            ax.set_xlim(0, DEPARTURE_ITERATIONS)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper left")
        axes[0][col].set_title(f"{TASK_NAMES[task]}, 3x3 stage")
        axes[1][col].set_xlabel("iteration")
    axes[0][0].set_ylabel("deterministic evaluation")
    axes[1][0].set_ylabel(f"training score (every {OFFICIAL_LOG_EVERY} iterations)")
    fig.suptitle(
        f"The departure study: CuCo's first {DEPARTURE_ITERATIONS} iterations, ours (corrected) against "
        "all-official, beside the official runs",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.text(
        0.5,
        0.005,
        f"{variant_note('corrected')}; {variant_note('official')}\ntraining score: ours the mean "
        "return of the last 20 training episodes, the official logs' of the last 10",
        ha="center",
        va="bottom",
        fontsize=7,
    )
    return save_figure(fig, out, "departures")
