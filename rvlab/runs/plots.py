"""The report's PNG plots, drawn with matplotlib's Agg renderer.

matplotlib is imported inside `make_plots` (it costs a second and most commands never plot), and only
through `Figure` + `FigureCanvasAgg`: no pyplot, so no global state, no display backend and no windows,
whatever `MPLBACKEND` says.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rvlab.runs.metrics import RunSet, task_labels

PLOTS = {
    "success_rates": "Success rates",
    "per_run": "Per-run breakdown",
    "latency_vs_exec": "LLM latency vs execution time",
    "skills": "Skills generated and reused",
    "per_task": "Verified share per task",
}
COLOURS = ["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860"]


def _figure(width: float = 7.0, height: float = 4.2) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, format="png")
    return path


def _integer_axis(ax: Any, top: float) -> None:
    """Counts: whole-number ticks, and head room for the legend."""
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(0, top * 1.3)


def _no_data(ax: Any, empty: bool) -> None:
    """An empty evaluation (no task attempted) says so instead of drawing blank axes."""
    if empty:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center", color="#777777",
                fontsize=14)


def _attempted(sets: list[RunSet]) -> int:
    return sum(len(r.attempted) for s in sets for r in s.runs)


def _run_labels(sets: list[RunSet]) -> list[str]:
    many = len(sets) > 1
    return [(f"{chr(65 + i)}{j + 1}" if many else f"run {j + 1}")
            for i, s in enumerate(sets) for j in range(len(s.runs))]


def _pct(value: float | None) -> float:
    return 100.0 * value if value is not None else 0.0


def plot_success_rates(sets: list[RunSet], path: Path) -> Path:
    fig, ax = _figure()
    metrics = [("success_rate", "success rate"), ("mean_run_success", "mean per-run success"),
               ("first_attempt_rate", "first-attempt success")]
    width = 0.8 / len(sets)
    for i, s in enumerate(sets):
        agg = s.aggregate()
        xs = [m + (i - (len(sets) - 1) / 2) * width for m in range(len(metrics))]
        ax.bar(xs, [_pct(agg[key]) for key, _ in metrics], width * 0.95, label=s.label, color=COLOURS[i % len(COLOURS)])
        per_run = [_pct(r.success_rate) for r in s.runs if r.success_rate is not None]
        ax.scatter([xs[1]] * len(per_run), per_run, color="black", s=12, zorder=3)
    ax.set_xticks(range(len(metrics)), [label for _, label in metrics])
    ax.set_ylim(0, 125)
    ax.set_yticks(range(0, 101, 20))
    ax.set_ylabel("% of attempted tasks (dots: single runs)")
    ax.set_title(PLOTS["success_rates"])
    _no_data(ax, _attempted(sets) == 0)
    ax.legend(fontsize=8, loc="upper center", ncol=len(sets))
    return _save(fig, path)


def plot_per_run(sets: list[RunSet], path: Path) -> Path:
    fig, ax = _figure()
    runs = [r for s in sets for r in s.runs]
    labels = _run_labels(sets)
    parts = {
        "first attempt": [sum(1 for t in r.attempted if t.get("first_attempt_success")) for r in runs],
        "after retries": [sum(1 for t in r.attempted if t.get("success") and not t.get("first_attempt_success"))
                          for r in runs],
        "failed": [sum(1 for t in r.attempted if not t.get("success")) for r in runs],
        "skipped": [len(r.tasks) - len(r.attempted) for r in runs],
    }
    bottom = [0] * len(runs)
    for (name, values), colour in zip(parts.items(), ["#55a868", "#8fd18f", "#c44e52", "#bbbbbb"]):
        ax.bar(range(len(runs)), values, 0.7, bottom=bottom, label=name, color=colour)
        bottom = [b + v for b, v in zip(bottom, values)]
    ax.set_xticks(range(len(runs)), labels, rotation=45 if len(runs) > 10 else 0)
    _integer_axis(ax, max(bottom + [1]))
    ax.set_ylabel("tasks")
    ax.set_title(PLOTS["per_run"])
    _no_data(ax, not any(bottom))
    ax.legend(fontsize=8, loc="upper center", ncol=4)
    return _save(fig, path)


def plot_latency_vs_exec(sets: list[RunSet], path: Path) -> Path:
    fig, ax = _figure()
    for i, s in enumerate(sets):
        xs = [float(t.get("llm_latency_s") or 0.0) for t in s.tasks]
        ys = [float(t.get("exec_wall_s") or 0.0) for t in s.tasks]
        ax.scatter(xs, ys, label=f"{s.label} ({len(xs)} tasks)", color=COLOURS[i % len(COLOURS)], s=24, alpha=0.8)
    top = max([1e-3] + [max(float(t.get("llm_latency_s") or 0), float(t.get("exec_wall_s") or 0))
                        for s in sets for t in s.tasks])
    ax.plot([0, top], [0, top], color="#999999", linewidth=0.8, linestyle="--", label="equal time")
    ax.set_xlabel("LLM latency per task (s)")
    ax.set_ylabel("execution wall time per task (s)")
    ax.set_title(PLOTS["latency_vs_exec"])
    _no_data(ax, not any(s.tasks for s in sets))
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_skills(sets: list[RunSet], path: Path) -> Path:
    fig, ax = _figure()
    runs = [r for s in sets for r in s.runs]
    labels = _run_labels(sets)
    series = {
        "skills stored": [r.reuse.learned for r in runs],
        "stored skills calling others": [r.reuse.composed for r in runs],
        "distinct skills reused": [len(r.reuse.reused) for r in runs],
    }
    width = 0.8 / len(series)
    for k, ((name, values), colour) in enumerate(zip(series.items(), COLOURS)):
        ax.bar([x + (k - 1) * width for x in range(len(runs))], values, width * 0.95, label=name, color=colour)
    ax.set_xticks(range(len(runs)), labels, rotation=45 if len(runs) > 10 else 0)
    _integer_axis(ax, max([1] + [v for values in series.values() for v in values]))
    ax.set_ylabel("skills")
    ax.set_title(PLOTS["skills"])
    _no_data(ax, _attempted(sets) == 0)
    ax.legend(fontsize=8, loc="upper center", ncol=3)
    return _save(fig, path)


def plot_per_task(sets: list[RunSet], path: Path) -> Path:
    """Per task, the share of runs that verified it: one bar per set, so two sets stand side by side."""
    fig, ax = _figure(width=max(7.0, 0.9 * len({r.name for s in sets for r in s.per_task()}) + 2))
    rows_by_set = [{r.name: r for r in s.per_task()} for s in sets]
    names = list(dict.fromkeys(name for rows in rows_by_set for name in rows))
    width = 0.8 / len(sets)
    for i, (label, rows) in enumerate(zip(task_labels(sets), rows_by_set)):
        xs = [x + (i - (len(sets) - 1) / 2) * width for x in range(len(names))]
        shares = [_pct(rows[n].share) if n in rows else 0.0 for n in names]
        ax.bar(xs, shares, width * 0.95, label=f"{label} ({len(sets[i].runs)} runs)", color=COLOURS[i % len(COLOURS)])
        for x, share, name in zip(xs, shares, names):  # "k/n" tells 0 of n apart from a task this set never ran
            if name in rows:
                ax.text(x, share + 2, f"{rows[name].verified}/{rows[name].runs}", ha="center", va="bottom", fontsize=7)
    if names:
        ax.set_xticks(range(len(names)), names, rotation=30 if len(names) > 3 else 0, ha="right" if len(names) > 3
                      else "center", fontsize=8)
        ax.legend(fontsize=8, loc="upper center", ncol=len(sets))
    else:
        ax.set_xticks([])
        _no_data(ax, True)
    ax.set_ylim(0, 125)
    ax.set_yticks(range(0, 101, 20))
    ax.set_xlabel("task")
    ax.set_ylabel("% of runs that verified the task")
    ax.set_title(PLOTS["per_task"])
    return _save(fig, path)


def make_plots(sets: list[RunSet], out_dir: Path) -> dict[str, Path]:
    """Write every plot into `out_dir`; returns name -> path. The per-task plot only when a set ran named
    tasks (a suite): a curriculum's task names differ from run to run, so bars per name would compare nothing."""
    out_dir.mkdir(parents=True, exist_ok=True)
    makers = {"success_rates": plot_success_rates, "per_run": plot_per_run, "latency_vs_exec": plot_latency_vs_exec,
              "skills": plot_skills}
    if any(s.named_tasks for s in sets):
        makers["per_task"] = plot_per_task
    return {name: maker(sets, out_dir / f"{name}.png") for name, maker in makers.items()}
