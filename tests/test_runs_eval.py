"""`rvlab eval`: independent runs as separate processes (fresh library and own seed each), then one report.

The evaluation is tests/local_eval.py's, made once per session (tests/test_runs_eval_ray.py compares the Ray
engine's with it): its parent in this process, its two runs real children started by the local engine."""

import json
import os

import pytest
from local_eval import local_eval

from rvlab.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.mark.timeout(600)  # two rvlab children, or waiting for the Ray test's process to finish making them
def test_eval_two_independent_runs_in_parallel_then_one_report(tmp_path_factory):
    made = local_eval(tmp_path_factory)
    out_dir, err = made.out_dir, made.err
    assert made.code == 0, err[-3000:]
    data = made.data  # exactly one JSON document on stdout
    runs = data["eval"]["runs"]
    assert [(r["index"], r["seed"], r["exit_code"]) for r in runs] == [(1, 0, 0), (2, 1, 0)]
    assert "eval: run 2/2 finished" in err and "[run 1] [task 1]" in err  # progress on stderr
    assert "eval: 1 of 2 runs done" in err and "eval: 2 of 2 runs done" in err  # the count

    # each run: its own home, library and run directory, started from the seed skills only
    libraries = []
    for r in runs:
        home = out_dir / f"run-{r['index']}"
        assert r["home"] == str(home) and len(r["run_dirs"]) == 1
        settings = json.loads((home / "runs" / os.path.basename(r["run_dirs"][0]) / "settings.json").read_text())
        assert settings["seed"] == r["seed"] and settings["settings"]["library"]["path"] == str(home / "library")
        sidecars = [json.loads(p.read_text()) for p in (home / "library" / "skills").glob("*/v*.json")]
        learned = [s for s in sidecars if s["provenance"]["source"] == "learned"]
        prov = learned[0]["provenance"] if learned else {}
        assert len(learned) == 1 and (prov.get("run_id") or prov.get("extra", {}).get("run_id")) in r["run_dirs"][0]
        libraries.append(home / "library")
    assert libraries[0] != libraries[1]

    [only] = data["sets"]
    agg = only["aggregate"]
    assert (agg["runs"], agg["tasks_attempted"]) == (2, 2)
    assert agg["tokens_total"] == sum(t["prompt_tokens"] + t["completion_tokens"]
                                      for r in only["runs"] for t in r["tasks"])
    assert sorted(r["seed"] for r in only["runs"]) == [0, 1]
    assert (out_dir / "report.md").read_text().startswith("# rvlab report")
    for png in data["plots"].values():
        assert open(png, "rb").read(8) == PNG_MAGIC and os.path.getsize(png) > 2000
    assert json.loads((out_dir / "eval.json").read_text())["outcomes"][1]["exit_code"] == 0


def test_eval_refuses_bad_counts_and_an_existing_evaluation(tmp_path, capsys):
    assert main(["eval", "--runs", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--runs must be at least 1" in capsys.readouterr().err
    (tmp_path / "old" / "run-1").mkdir(parents=True)
    assert main(["eval", "--runs", "1", "--llm", "scripted", "--out", str(tmp_path / "old")]) == 2
    assert "already holds an evaluation" in capsys.readouterr().err
