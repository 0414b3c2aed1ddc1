"""An evaluation in which no task was attempted draws "no data" on every plot instead of blank axes
(issue 16)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rvlab.runs import plots
from rvlab.runs.metrics import RunSet


@pytest.mark.parametrize("plot", [plots.plot_success_rates, plots.plot_per_run, plots.plot_latency_vs_exec,
                                  plots.plot_skills, plots.plot_per_task])
def test_an_empty_set_says_no_data(plot, tmp_path: Path, monkeypatch) -> None:
    drawn = []
    save = plots._save
    monkeypatch.setattr(plots, "_save", lambda fig, path: drawn.append(fig) or save(fig, path))
    path = plot([RunSet("empty", [])], tmp_path / "plot.png")
    assert path.read_bytes().startswith(b"\x89PNG")
    (fig,) = drawn
    assert "no data" in [t.get_text() for ax in fig.axes for t in ax.texts]
