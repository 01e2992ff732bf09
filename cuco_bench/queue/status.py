"""``cuco-bench queue status``: each entry's state and progress, the core-hours left, the scheduler's state."""

from __future__ import annotations

import json
from pathlib import Path

from ..locks import lock_is_stale
from .cpu import cpu_text
from .entries import DEFAULT_SCALE, Entry, parse_queue, repeated_lines
from .estimates import larger_stage_ahead, remaining_core_hours, run_budget, sibling_core_hours
from .runs import goes_first, is_done, lock_holder, progress_rows


def state_path(queue) -> Path:
    """Where a running scheduler keeps what it knows beyond the files (its pid, its failed entries)."""
    queue = Path(queue)
    return queue.parent / f".{queue.name}.state.json"


def read_state(queue) -> dict:
    try:
        state = json.loads(state_path(queue).read_text())
        return state if isinstance(state, dict) else {}
    except (OSError, ValueError):
        return {}


def scheduler_alive(state: dict) -> bool:
    return bool(state.get("pid")) and not lock_is_stale(f"{state.get('host', '')} {state.get('pid')}")


def status_rows(entries: list[Entry], results, state: dict | None = None) -> list[dict]:
    """One dict per entry, in queue order: its state (done / running / started / waiting / failed),
    progress and remaining core-hours (None: not estimated; 0 for a done entry): a started run's from
    its own rows, a run not started from its other seeds' (``from_sibling``)."""
    state = state or {}
    failed = state.get("failed") or {}
    done = {e: is_done(e, results) for e in entries}
    running, seen = set(), set()
    for e in entries:  # a live lock: the run's first entry not done is the one running
        p = e.path(results)
        if not done[e] and p not in seen:
            seen.add(p)
            if lock_holder(p) is not None:
                running.add(e)
    out = []
    for e in entries:
        rows = progress_rows(e.path(results))
        last = rows[-1] if rows else {}
        budget = run_budget(e, results)
        env = int(float(last.get("env_steps") or 0))
        if done[e]:
            st = "done"
        elif e in running:
            st = "running"
        elif e.ident in failed:
            st = "failed"
        else:
            st = "started" if rows else "waiting"
        left = 0.0 if done[e] else remaining_core_hours(rows, budget, e.stop_after)
        sibling = left is None and not rows and not done[e]
        if sibling:
            left = sibling_core_hours(e, results)
            sibling = left is not None
        stage = ""
        if last.get("stage"):
            stage = f"stage {last['stage']}" + (f" ({last['size']}x{last['size']})" if last.get("size") else "")
        out.append(
            {
                "entry": e,
                "line": e.line,
                "task": e.task,
                "algo": e.algo,
                "seed": e.seed,
                "scale": e.scale,
                "stop_after": e.stop_after,
                "state": st,
                "steps": len(rows),
                "env_steps": env,
                "budget": budget,
                "stage": stage,
                "wall_h": float(last.get("wall_time") or 0) / 3600 if rows else 0.0,
                "left_h": left,
                "from_sibling": sibling,
                "lower_bound": st not in ("done", "failed") and larger_stage_ahead(e.task, rows, budget, e.stop_after),
                "failure": failed.get(e.ident) if st == "failed" else None,
            }
        )
    return out


def totals(rows: list[dict], results, slots: int = 2) -> dict:
    """The remaining core-hours of the rows' runs (entries naming one run counted once: the larger of
    their estimates, the later ones including the earlier), the runs not estimated, and the wall hours
    at ``slots`` runs at once (each run on the first slot free, in the order the scheduler starts them)."""
    per_run, unknown = {}, set()
    for r in rows:
        if r["state"] in ("done", "failed"):
            continue
        p = r["entry"].path(results)
        if r["left_h"] is None:
            unknown.add(p)
        else:
            per_run[p] = max(per_run.get(p, 0.0), r["left_h"])
    unknown -= set(per_run)
    order = sorted(per_run, key=lambda p: next(i for i, r in enumerate(rows) if r["entry"].path(results) == p))
    order.sort(
        key=lambda p: (
            not any(
                goes_first(r["entry"], r["steps"] > 0)  # as runnable orders them
                for r in rows
                if r["entry"].path(results) == p
            )
        )
    )
    free = [0.0] * max(1, int(slots))
    for p in order:
        i = free.index(min(free))
        free[i] += per_run[p]
    return {
        "core_h": sum(per_run.values()),
        "runs": len(per_run),
        "unknown": len(unknown),
        "wall_h": max(free) if per_run else 0.0,
        "slots": max(1, int(slots)),
    }


def algo_label(e: Entry) -> str:
    """The status table's algo column: the algorithm, and what sets the entry's run apart from the plain
    one: another scale, a results subfolder, settings (``cuco (small)``, ``cuco [study-tokens]
    token_order=grid``)."""
    return (
        e.algo
        + ("" if e.scale == DEFAULT_SCALE else f" ({e.scale})")
        + (f" [{e.subdir}]" if e.subdir else "")
        + "".join(f" {k}={v}" for k, v in e.sets)
    )


def status_table(queue, slots: int = 2) -> str:
    """``cuco-bench queue status``: a row per entry and the totals."""
    queue = Path(queue)
    entries = parse_queue(queue)
    results = queue.parent
    state = read_state(queue)
    rows = status_rows(entries, results, state)
    head = [
        "line",
        "task",
        "algo",
        "seed",
        "stop-after",
        "state",
        "steps",
        "env steps",
        "stage",
        "wall h",
        "left core-h",
    ]
    table = []
    for r in rows:
        pct = (
            f"{r['env_steps']:,}/{r['budget']:,} ({100 * r['env_steps'] / r['budget']:.1f}%)"
            if r["budget"] and r["steps"]
            else "-"
        )
        table.append(
            [
                str(r["line"]),
                r["task"],
                algo_label(r["entry"]),
                str(r["seed"]),
                str(r["stop_after"] or "-"),
                r["state"],
                str(r["steps"]),
                pct,
                r["stage"] or "-",
                f"{r['wall_h']:.2f}" if r["steps"] else "-",
                "?"
                if r["left_h"] is None
                else ("~" if r["from_sibling"] else "") + f"{r['left_h']:.1f}" + ("+" if r["lower_bound"] else ""),
            ]
        )
    width = [max(len(h), *(len(t[i]) for t in table)) if table else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, width)).rstrip()]
    lines += ["  ".join(c.ljust(w) for c, w in zip(t, width)).rstrip() for t in table]
    t = totals(rows, results, slots)
    sib = len({r["entry"].path(results) for r in rows if r["from_sibling"] and r["state"] not in ("done", "failed")})
    not_est = "".join(
        [
            f"; {sib} of them not started, estimated from another seed (~)" if sib else "",
            f"; +{t['unknown']} not started, not estimated (?)" if t["unknown"] else "",
        ]
    )
    low = any(r["lower_bound"] and r["left_h"] is not None for r in rows)
    lines.append(
        f"remaining: {'at least ' if low else ''}{t['core_h']:.1f} core-hours over {t['runs']} run(s)"
        f"{not_est}; at {t['slots']} slot(s) about {t['wall_h']:.1f} h of wall time"
    )
    if sib:
        lines.append(
            "~: a run not started, at the median core-hours of its other seeds' runs of the same task, "
            "method, scale and settings that have done what it asks (each at its own pace, stage by stage)"
        )
    if low:
        lines.append(
            "+: measured in a stage smaller than one still ahead of the run (or of its stop-after); "
            "larger stages run slower per step, so more"
        )
    for r in rows:
        if r["failure"]:
            lines.append(f"line {r['line']} failed: {r['failure']}")
    lines += repeated_lines(entries)
    if scheduler_alive(state):
        cpu = state.get("cpu")
        used = (
            f"; it and its runs used {cpu_text(cpu)} (as of its last state write)"
            if isinstance(cpu, dict) and {"core_h", "wall_h", "share", "cores"} <= set(cpu)
            else ""
        )
        lines.append(
            f"scheduler: running (pid {state['pid']}, {state.get('slots', '?')} slots, since "
            f"{state.get('since', '?')}){used}"
        )
    else:
        lines.append("scheduler: not running")
    return "\n".join(lines)
