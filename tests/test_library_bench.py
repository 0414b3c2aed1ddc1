"""`rvlab bench library` works and reports every figure (the figures themselves are not asserted)."""

from __future__ import annotations

import json

from rvlab.bench import library as bench


def test_bench_reports_all_figures(monkeypatch, capsys) -> None:
    real = bench.run_bench
    monkeypatch.setattr(bench, "run_bench", lambda progress=None: real(queries=5, sizes=(10, 30), progress=progress))
    assert bench.cmd_bench_library(type("Args", (), {"json": True})(), None) == 0
    out, err = capsys.readouterr()
    data = json.loads(out)
    assert data["model"] == "all-MiniLM-L6-v2" and data["mode"] == "local"
    assert set(data["query_ms"]) == set(data["reindex_s"]) == set(data["index_search_ms"]) == {"10", "30"}
    assert {"p50", "p95", "mean", "max"} <= set(data["query_ms"]["10"])
    assert data["embed_ms_per_description"]["batched"] > 0 and data["query_target_ms_at_1000"] == 20.0
    assert data["meets_query_target"] is None  # no 1,000-skill run here
    assert "bench library:" in err
    assert "bench library: 0 of 11 phases done · loading the embedding model" in err  # a count and a phase


def test_synthetic_descriptions_are_distinct() -> None:
    assert len({bench.synthetic_description(i) for i in range(1000)}) == 1000
