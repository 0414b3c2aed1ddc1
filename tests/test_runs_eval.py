"""`rvlab eval`: independent runs as separate processes (fresh library and own seed each), then one report."""

import json
import os
import subprocess
import sys

from rvlab.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_eval_two_independent_runs_in_parallel_then_one_report(tmp_path):
    out_dir = tmp_path / "eval"
    env = {k: v for k, v in os.environ.items() if not k.startswith("RVLAB_")}
    done = subprocess.run([sys.executable, "-m", "rvlab", "--home", str(tmp_path / "home"), "eval", "--runs", "2",
                           "--tasks", "1", "--llm", "scripted", "--jobs", "2", "--out", str(out_dir), "--json"],
                          capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    data = json.loads(done.stdout)  # exactly one JSON document on stdout
    runs = data["eval"]["runs"]
    assert [(r["index"], r["seed"], r["exit_code"]) for r in runs] == [(1, 0, 0), (2, 1, 0)]
    assert "eval: run 2/2 finished" in done.stderr and "[run 1] [task 1]" in done.stderr  # progress on stderr
    assert "eval: 1 of 2 runs done" in done.stderr and "eval: 2 of 2 runs done" in done.stderr  # the count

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
