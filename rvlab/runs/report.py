"""`report.md` (and its JSON twin) from one or two sets of runs.

Markdown because it reads as text in a terminal, renders on any forge and diffs cleanly between two
evaluations. The JSON carries the same numbers unrounded by formatting, for scripts.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from rvlab.agents.llm.base import backend_label
from rvlab.runs.metrics import RunMetrics, RunSet, TaskRow, critic_judged, library_label, task_labels
from rvlab.runs.rundir import SEED_LIBRARY
from rvlab.runs.metrics import __doc__ as METRICS_DOC

Fmt = Callable[[Any], str]


def pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def num(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def yes_no(value: Any) -> str:
    return "-" if value is None else ("yes" if value else "no")


def md_table(header: list[str], rows: list[list[str]]) -> str:
    def cell(text: Any) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


AGGREGATE_ROWS: list[tuple[str, str, Fmt]] = [
    ("runs", "runs", str),
    ("tasks attempted", "tasks_attempted", str),
    ("tasks completed", "tasks_completed", str),
    ("success rate", "success_rate", pct),
    ("mean per-run success", "mean_run_success", pct),
    ("mean attempts", "mean_attempts", num),
    ("first-attempt success", "first_attempt_rate", pct),
    ("total tokens", "tokens_total", str),
    ("mean tokens per successful task", "mean_tokens_per_success", lambda v: num(v, 1)),
    ("mean session duration (s)", "mean_duration_s", lambda v: num(v, 1)),
    ("LLM calls", "llm_calls", str),
    ("LLM latency, total (s)", "llm_latency_s", lambda v: num(v, 1)),
    ("LLM s per verified task", "llm_s_per_verified_task", lambda v: num(v, 1)),
    ("prompt evaluation, total (s, server)", "prompt_eval_s", lambda v: num(v, 1)),
    ("generation, total (s, server)", "generation_s", lambda v: num(v, 1)),
    ("cached share of prompt tokens", "cached_share", pct),
    ("execution wall time, total (s)", "exec_wall_s", lambda v: num(v, 1)),
]


def _agreement(agg: dict[str, Any]) -> str:
    return f"{pct(agg['critic_agreement'])} ({agg['agreements']}/{agg['verdicts_comparable']})"


def _reuse_rows(reuses: list[dict[str, Any]]) -> list[list[str]]:
    return [
        ["skills stored"] + [str(r["learned"]) for r in reuses],
        ["stored skills calling other skills"] + [f"{pct(r['share_composed'])} ({r['composed']}/{r['learned']})"
                                                  for r in reuses],
        ["mean lines of code, composed skills"] + [f"{num(r['composed_loc_mean'], 1)} (n={r['composed_skills']})"
                                                   for r in reuses],
        ["mean lines of code, primitive skills"] + [f"{num(r['primitive_loc_mean'], 1)} (n={r['primitive_skills']})"
                                                    for r in reuses],
        ["most reused skills"] + [", ".join(f"{k} x{v}" for k, v in list(r["reused"].items())[:5]) or "-"
                                  for r in reuses],
        ["learned skills calling a learned skill"] + [_composed_cell(r.get("composition")) for r in reuses],
        ["composed skills: own / inlined lines"] + [_lines_cell(r.get("composition")) for r in reuses],
        ["verified tasks solved by reuse"] + [_solved_cell(r.get("solved_by_reuse")) for r in reuses],
    ]


def _solved_cell(s: dict[str, Any] | None) -> str:
    if not s or not s.get("verified"):
        return "-"
    return (f"{s['by_composed_skill'] + s['by_existing_skill']}/{s['verified']} ({s['by_composed_skill']} by a "
            f"composed skill, {s['by_existing_skill']} by an existing one)" +
            (f", {s['directly']} by direct reuse with no planner call" if s.get("directly") else ""))


def _composed_cell(c: dict[str, Any] | None) -> str:
    if not c:
        return "-"
    return f"{pct(c['rate'])} ({c['composed']}/{c['learned']}), call trees up to {c['max_depth']} levels"


def _lines_cell(c: dict[str, Any] | None) -> str:
    skills = (c or {}).get("skills") or []
    if not skills:
        return "-"
    return f"{sum(s['own_lines'] for s in skills)} / {sum(s['inlined_lines'] for s in skills)} (n={len(skills)})"


def _verified_by(agg: dict[str, Any]) -> str:
    by = agg.get("verified_by") or {}
    return f"{by.get('checks', 0)} by checks, {by.get('critic', 0)} by the critic alone (critic-only)"


def _meant_rows(aggs: list[dict[str, Any]]) -> list[list[str]]:
    """Done as meant beside verified, for sets whose tasks had a hidden judge (none: no rows)."""
    meant = [a.get("done_as_meant") or {} for a in aggs]
    if not any(m.get("judged") or m.get("cannot_say") for m in meant):
        return []
    return [["done as meant (hidden judge)"] + [f"{pct(m.get('rate'))} ({m.get('done_as_meant', 0)}/"
                                                f"{m.get('judged', 0)})" for m in meant],
            ["verified but not done as meant"] + [str(m.get("verified_not_meant", 0)) for m in meant]] + \
        ([["judge cannot say (another layout, or a judge that fits no scene)"]
          + [str(m.get("cannot_say", 0)) for m in meant]] if any(m.get("cannot_say") for m in meant) else [])


def aggregate_table(sets: list[RunSet]) -> str:
    aggs = [s.aggregate() for s in sets]
    rows = [[label] + [fmt(a[key]) for a in aggs] for label, key, fmt in AGGREGATE_ROWS]
    rows.append(["tasks completed, by whom"] + [_verified_by(a) for a in aggs])
    rows += _meant_rows(aggs)
    rows.append(["critic agreement (programmatic vs LLM)"] + [_agreement(a) for a in aggs])
    rows += _reuse_rows([a["reuse"] for a in aggs])
    return md_table(["metric"] + [s.label for s in sets], rows)


def run_table(runs: list[RunMetrics]) -> str:
    header = ["#", "run", "backend", "model", "scene", "seed", "attempted", "completed", "success", "first attempt",
              "mean attempts", "tokens", "LLM s", "exec s", "critic agreement", "skills stored", "duration s", "notes"]
    rows = []
    for i, r in enumerate(runs, 1):
        reuse = r.reuse
        rows.append([str(i), r.run_id, r.backend, r.model, r.scene, "-" if r.seed is None else str(r.seed),
                     str(len(r.attempted)), str(len(r.completed)), pct(r.success_rate), pct(r.first_attempt_rate),
                     num(r.mean_attempts), str(r.tokens), num(r.total("llm_latency_s"), 1),
                     num(r.total("exec_wall_s"), 1), f"{pct(r.agreement_rate)} ({r.agreements}/{r.comparable})",
                     str(reuse.learned), num(r.duration_s, 1), _run_notes(r)])
    return md_table(header, rows)


NOT_STORED = "nothing stored (--no-store: loop.store = false)"
"""A run that verified skills but stored none, as the report says it."""


def _run_notes(run: RunMetrics) -> str:
    notes = [run.interrupted or "", NOT_STORED if run.store is False else ""]
    return "; ".join(n for n in notes if n)


def task_table(run: RunMetrics) -> str:
    header = ["#", "task", "difficulty", "attempts", "result", "first attempt", "LLM calls", "tokens", "LLM s",
              "exec s", "checks", "critic", "skill"]
    rows = []
    for i, t in enumerate(run.tasks, 1):
        result = "skipped" if t.get("skipped") else ("success" if t.get("success") else "failed")
        rows.append([str(i), str(t.get("name", "")), str(t.get("difficulty", "")), str(t.get("attempts", 0)), result,
                     yes_no(t.get("first_attempt_success")) if not t.get("skipped") else "-",
                     str(t.get("llm_calls", 0)),
                     str(int(t.get("prompt_tokens") or 0) + int(t.get("completion_tokens") or 0)),
                     num(float(t.get("llm_latency_s") or 0), 2), num(float(t.get("exec_wall_s") or 0), 2),
                     "critic-only" if critic_judged(t) else yes_no(t.get("checks_passed")),
                     yes_no(t.get("critic_success")), _skill_cell(t)])
    return md_table(header, rows) if rows else "(no finished tasks)"


def _skill_cell(task: dict[str, Any]) -> str:
    """The task's skill, and the library skill direct reuse called (`reused: NAME@V`; planned after it failed)."""
    cell = str(task.get("skill") or "-")
    if task.get("reused"):
        cell += f"; reused: {task['reused']}" + ("" if task.get("reuse_verified") else " (failed, then planned)")
    return cell


def llm_time_table(llm_time: dict[str, Any]) -> str:
    """A row per role and the total: where the LLM time went, as the server reported it."""
    header = ["role", "calls", "LLM s", "prompt eval s", "generation s", "split reported", "load s",
              "cached share", "prompt tokens (counted)", "prompt tokens evaluated", "completion tokens"]

    def row(name: str, d: dict[str, Any]) -> list[str]:
        evaluated = d["prompt_tokens_evaluated"]
        return [name, str(d["calls"]), num(d["llm_s"], 1), num(d["prompt_eval_s"], 1), num(d["generation_s"], 1),
                f"{d['split_calls']}/{d['calls']}", num(d["load_s"], 1),
                f"{pct(d['cached_share'])} ({d['cache_calls']}/{d['calls']})", str(d["prompt_tokens"]),
                "-" if evaluated is None else f"{evaluated} ({d['evaluated_calls']}/{d['calls']})",
                str(d["completion_tokens"])]

    rows = [row(role, d) for role, d in llm_time["per_role"].items()] + [row("all", llm_time["total"])]
    return md_table(header, rows)


def llm_time_text(sets: list[RunSet]) -> str:
    """The LLM time section's body: per set, the per-verified-task figure, the role table and what tokens count."""
    parts = []
    for s in sets:
        lt = s.llm_time()
        if not lt["total"]["calls"]:
            continue
        per_task = lt["llm_s_per_verified_task"]
        head = f"**{s.label}**: " if len(sets) > 1 else ""
        parts += [head + (f"{num(per_task, 1)} LLM s per verified task ({lt['verified_tasks']} verified)."
                          if per_task is not None else "no verified task."), "", llm_time_table(lt), ""]
        parts += [f"- prompt tokens in {n} call(s): {lt['counts'][kind]}"
                  for kind, n in lt["total"]["prompt_tokens_counted"].items()] + [""]
    return "\n".join(parts).strip()


def skills_table(run: RunMetrics) -> str:
    learned = [s for s in run.skills if s.origin == "learned"]
    if not learned:
        return "(none: --no-store, loop.store = false)" if run.store is False else "(no skills stored)"
    return md_table(["skill", "task", "calls", "lines of code", "read from"],
                    [[f"{s.name}@{s.version}", "-" if s.task_id is None else str(s.task_id + 1),
                      ", ".join(s.calls) or "(robot API only)", str(s.loc), s.found_in] for s in learned])


def _failures(row: TaskRow | None, width: int = 160) -> str:
    if row is None or not row.failures:
        return "-"
    many = row.runs > 1
    return "; ".join(reason[:width] + ("..." if len(reason) > width else "") + (f" ({n} runs)" if many else "")
                     for reason, n in row.failures.items())


def _task_cells(row: TaskRow | None, meant: bool = False) -> list[str]:
    if row is None:
        return ["-"] * (5 if meant else 3)
    verified = f"{row.verified}/{row.runs}" + (f" ({row.critic_judged} critic-only)" if row.critic_judged else "")
    cells = [verified, num(row.mean_attempts), num(row.mean_tokens, 0)]
    if meant:
        cells += [f"{row.meant}/{row.judged}" if row.judged else "-", str(row.verified_not_meant)]
    return cells


def _judged(sets: list[RunSet]) -> bool:
    """Whether any task of the sets had a hidden judge (then the per-task figures show "done as meant")."""
    return any(r.judged for s in sets for r in s.per_task())


def verified_line(sets: list[RunSet]) -> str:
    """The overall figure, `seed skills: 5/12 verified vs library x: 9/12`: over every (task, run) pair, how
    many verified the task."""
    parts, meant = [], []
    for label, s in zip(task_labels(sets), sets):
        rows = s.per_task()
        parts.append(f"{label}: {sum(r.verified for r in rows)}/{sum(r.runs for r in rows)}")
        if any(r.judged for r in rows):
            meant.append(f"{label}: {sum(r.meant for r in rows)}/{sum(r.judged for r in rows)} done as meant, "
                         f"{sum(r.verified_not_meant for r in rows)} verified but not done as meant")
    line = parts[0] + " verified" + "".join(f" vs {p}" for p in parts[1:]) + " (task runs)"
    return line + ("\n\n" + "; ".join(meant) + " (hidden judge on the final state)" if meant else "")


def per_task_table(sets: list[RunSet]) -> str:
    """A row per task name; with two sets, each column twice, side by side."""
    labels = task_labels(sets)
    rows_by_set = [{r.name: r for r in s.per_task()} for s in sets]
    names = list(dict.fromkeys(name for rows in rows_by_set for name in rows))
    if not names:
        return "(no finished tasks)"
    meant = _judged(sets)
    columns = ["verified (runs)", "mean attempts", "mean tokens"] + \
        (["done as meant (runs)", "verified, not as meant"] if meant else [])
    header = ["task"] + [f"{c}: {label}" if len(sets) > 1 else c for c in columns for label in labels] + \
        [f"why it failed: {label}" if len(sets) > 1 else "why it failed" for label in labels]
    table = []
    for name in names:
        cells = [_task_cells(rows.get(name), meant) for rows in rows_by_set]
        table.append([name] + [c[i] for i in range(len(columns)) for c in cells]
                     + [_failures(rows.get(name)) for rows in rows_by_set])
    return md_table(header, table)


def per_task_text(sets: list[RunSet]) -> str:
    """The per-task section's body, or "" when no set ran named tasks (a curriculum's names differ per run)."""
    if not any(s.named_tasks for s in sets):
        return ""
    return verified_line(sets) + "\n\n" + per_task_table(sets)


KEPT = "gained no skill: the runs verified skills but stored none (--no-store)"
"""What the origin line says of a set whose runs stored nothing (use counts still change, skills do not)."""


def origin_lines(sets: list[RunSet]) -> list[str]:
    """What each set's evaluation ran: the suite, the starting library and whether the runs stored what they
    verified (when eval.json records them; for runs of no evaluation, only a set that stored nothing)."""
    lines = []
    for s in sets:
        if s.suite is None and s.library is None:
            if s.store is False:
                lines.append(f"- {s.label}: each run's library {KEPT}.")
            continue
        suite = f"suite **{s.suite.get('name')}** ({s.suite.get('path')})" if s.suite else "the curriculum"
        start = "seed skills only" if s.library == SEED_LIBRARY else \
            f"a copy of {s.library} ({library_label(s.library)})" if s.library else "(not recorded)"
        lines.append(f"- {s.label}: {suite}; each run's library started from {start}"
                     + (f" and {KEPT}, so every task met it as it was" if s.store is False else "") + ".")
    return lines


def _definitions() -> str:
    text = (METRICS_DOC or "").split("Definitions", 1)[-1]
    body = text.split("\n", 1)[-1].strip()
    return body + "\n- skill reuse: a stored skill is *composed* when it calls another skill with `skills.call`; " \
                  "lines of code are non-blank lines that are not only a comment; primitive skills include the " \
                  "library's seed skills (each distinct seed counted once)."


def render_markdown(sets: list[RunSet], plots: dict[str, Path] | None, out_dir: Path) -> str:
    many = len(sets) > 1
    n_runs = sum(len(s.runs) for s in sets)
    parts = ["# rvlab report", "",
             f"Generated {time.strftime('%Y-%m-%d %H:%M:%S')} from {n_runs} run(s)"
             + (" in " + " vs ".join(f"**{s.label}**" for s in sets) if many else f": **{sets[0].label}**") + ".",
             ""]
    origins = origin_lines(sets)
    if origins:
        parts += ["Evaluation:" if any(s.origin for s in sets) else "Runs:", "", *origins, ""]
    parts += ["## Aggregate", "", aggregate_table(sets), ""]
    llm_time = llm_time_text(sets)
    if llm_time:
        parts += ["## LLM time", "", llm_time, ""]
    tasks = per_task_text(sets)
    if tasks:
        parts += ["## Per task", "", tasks, ""]
    if plots:
        from rvlab.runs.plots import PLOTS

        parts += ["## Plots", ""]
        for name, path in plots.items():
            rel = path.relative_to(out_dir) if path.is_relative_to(out_dir) else path
            parts += [f"![{PLOTS.get(name, name)}]({rel.as_posix()})", ""]
    for s in sets:
        parts += [f"## Runs ({s.label})", "", run_table(s.runs) if s.runs else "(no runs)", ""]
    parts += ["## Tasks per run", ""]
    for i, s in enumerate(sets):
        for j, r in enumerate(s.runs, 1):
            tag = f"{chr(65 + i)}{j}" if many else f"run {j}"
            seed = "-" if r.seed is None else r.seed
            parts += [f"### {tag}: {r.run_id} ({backend_label(r.backend, r.model)}, seed {seed})", "",
                      task_table(r), ""]
            if r.interrupted:
                parts += [f"Note: {r.interrupted}; resume it with `rvlab --auto --resume {r.path}`.", ""]
            parts += ["Skills stored:", "", skills_table(r), ""]
    parts += ["## Definitions", "", _definitions(), ""]
    return "\n".join(parts)


@dataclass
class ReportFiles:
    out_dir: Path
    markdown: Path
    json_path: Path
    plots: dict[str, Path]
    data: dict[str, Any]


def report_data(sets: list[RunSet]) -> dict[str, Any]:
    return {"sets": [s.to_dict() for s in sets]}


def write_report(sets: list[RunSet], out_dir: Path, plots: bool = True) -> ReportFiles:
    """Write `report.md`, `report.json` and `plots/*.png` into `out_dir`."""
    out_dir.mkdir(parents=True, exist_ok=True)
    made: dict[str, Path] = {}
    if plots:
        from rvlab.runs.plots import make_plots

        made = make_plots(sets, out_dir / "plots")
    md_path = out_dir / "report.md"
    md_path.write_text(render_markdown(sets, made, out_dir), encoding="utf-8")
    data = report_data(sets) | {"report": str(md_path), "plots": {k: str(v) for k, v in made.items()}}
    json_path = out_dir / "report.json"
    json_path.write_text(json.dumps(data, indent=2, default=str), encoding="utf-8")
    return ReportFiles(out_dir, md_path, json_path, made, data)
