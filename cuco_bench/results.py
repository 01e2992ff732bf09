"""Reading results: run directories' summaries and progress rows as DataFrames, with the settings each
run differs in from its scale's defaults."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .registry import resolve_algorithm
from .store import CONFIG_FORMAT, CONFIG_KEYS, SUMMARY_FORMAT, SUMMARY_NUMBERS, RunDir, check_numbers, read_json


def changed_settings(config: dict) -> dict | None:
    """The settings a run ran with (its config.json's ``algo_config``) that differ from its algorithm's
    preset at its scale, as {name: value}: {} for a run of the defaults. The algorithm is resolved by
    its name, so a named variant (``cuco+corrected``) is compared with its variant's presets. None when
    the settings cannot be checked: this code knows no such algorithm, variant or scale (e.g. a retired
    variant's runs), or the record's settings are not that algorithm's (one missing, or one it lacks)."""
    try:
        preset = resolve_algorithm(config["algo"]).Config.preset(config["scale"]).to_dict()
    except (KeyError, ValueError):
        return None
    ran = config.get("algo_config")
    if not isinstance(ran, dict) or set(ran) != set(preset):
        return None
    preset = json.loads(json.dumps(preset))  # as config.json holds it (tuples are lists)
    return {k: v for k, v in ran.items() if v != preset[k]}


def settings_text(changed: dict | None) -> str:
    """``changed_settings``' result as ``--set`` writes it: "pop_size=4 lr=0.001" ("" for none)."""
    return " ".join(f"{k}={v}" for k, v in sorted((changed or {}).items()))


def load_runs(paths) -> pandas.DataFrame:  # noqa: F821
    """Summaries of run directories (or directories holding them, searched recursively) as a DataFrame,
    one row per run; unfinished runs appear with ``status`` 'running' or 'partial'. ``settings``: the
    settings in which the run differs from its scale's defaults (:func:`changed_settings`, as
    :func:`settings_text` writes them; "" for none); ``settings_checked``: False where they could not be
    compared (an algorithm or variant this code does not know)."""
    import pandas as pd  # (import cost: loaded only when a table of runs is asked for)

    rows = []
    cols = [
        "run_dir",
        "task",
        "algo",
        "seed",
        "scale",
        "budget",
        "status",
        "final_score",
        "settings",
        "settings_checked",
    ]
    for root in [Path(p) for p in (paths if isinstance(paths, (list, tuple)) else [paths])]:
        cands = [root] if (root / "config.json").exists() else sorted(p.parent for p in root.rglob("config.json"))
        for d in cands:
            cfg = read_json(d / "config.json", "run config", CONFIG_KEYS, reads=CONFIG_FORMAT)
            row = {
                "run_dir": str(d),
                "task": cfg["task"],
                "algo": cfg["algo"],
                "seed": cfg["seed"],
                "scale": cfg["scale"],
                "budget": cfg["budget"],
            }
            rd = RunDir(d)
            if rd.summary_path.exists():
                s = read_json(rd.summary_path, "run summary", reads=SUMMARY_FORMAT)
                check_numbers(s, SUMMARY_NUMBERS, f"run summary {str(rd.summary_path)!r}")
                row.update({k: v for k, v in s.items() if not isinstance(v, (dict, list))})
                # finished without a body: the algorithm never produced a valid one (scored 0)
                row["no_body"] = "best_body" in s and s["best_body"] is None
            else:
                prog = rd.read_progress()
                row["status"] = "partial" if prog else "started"
                if prog:
                    row["env_steps"] = int(float(prog[-1]["env_steps"]))
                    row["best_score"] = float(prog[-1]["best_score"]) if prog[-1].get("best_score") else np.nan
            changed = changed_settings(cfg)
            row["settings"], row["settings_checked"] = settings_text(changed), changed is not None
            rows.append(row)
    return pd.DataFrame(rows, columns=None if rows else cols)


def load_progress(paths) -> pandas.DataFrame:  # noqa: F821
    """Every progress row of the given runs, with their task, algorithm, seed and scale (and their
    ``settings``: :func:`load_runs`). ``best_score_run``, derived here, is the best score over the whole
    run so far: the running maximum of ``best_score``, which for CuCo is the best evaluation of the
    curriculum stage the row is in (it starts anew, so falls, at each stage change); for the population
    methods the two are the same."""
    import pandas as pd  # (import cost: loaded only when a table of runs is asked for)

    frames = []
    for _, run in load_runs(paths).iterrows():
        prog = RunDir(run["run_dir"]).read_progress()
        if prog:
            df = pd.DataFrame(prog)
            for c in df.columns:
                converted = pd.to_numeric(df[c], errors="coerce")
                if converted.notna().sum() == (df[c] != "").sum():  # a numeric column (blanks are NaN)
                    df[c] = converted
            if "best_score" in df and df["best_score"].dtype.kind == "f":
                df["best_score_run"] = df["best_score"].cummax().ffill()
            for k in ("task", "algo", "seed", "scale", "run_dir", "settings", "settings_checked"):
                df[k] = run[k]
            frames.append(df)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
