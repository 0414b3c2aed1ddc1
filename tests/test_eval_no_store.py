"""`rvlab eval --suite FILE --library seed --no-store`: every child run gets `--no-store`, so each suite task
meets the starting library as it is (Voyager's "without skill library" ablation: the seed condition does
not learn within the suite), and the plan, the report and each run's JSON summary say so. Old eval.json
files, without the field, still read as runs that stored.

The LLM is the scripted backend: a labelled offline stand-in, not an LLM. What is tested is the plumbing
(what the children were told, what their libraries hold afterwards, what the files say), not learning.
"""

import json
import os
import re
from pathlib import Path

import pytest
from inprocess import completed, without_rvlab_settings

from rvlab.cli import main
from rvlab.library.store import default_seed_dir
from rvlab.runs import evaluate
from rvlab.runs.metrics import RunSet
from rvlab.runs.report import origin_lines
from rvlab.runs.rundir import read_eval_info, shared_eval_info

SUITE = """\
name = "mini_no_store"
description = "Two tabletop tasks: the second could reuse what the first stores, if anything were stored"
scene = "tabletop"

[[tasks]]
name = "red_cube_in_box"
description = "Put cube_red in the box."
checks = [{ check = "in_box", obj = "cube_red" }]

[[tasks]]
name = "stack_yellow_on_blue"
description = "Stack cube_yellow on top of cube_blue."
checks = [{ check = "on_top", a = "cube_yellow", b = "cube_blue" }]
"""
RUNS = 1  # one real child: what a child told --no-store does; that every child of a many-run evaluation is
# told it is the plan's, checked for two runs by test_every_way_of_saying_no_store_reaches_the_plan_and_each_child
# (a second real child cost another interpreter importing torch and loading the embedding model, ~14 s of CPU)
NOT_STORED_NOTICE = "verified; not stored (loop.store = false)"  # the loop's notice (rvlab/loop/storing.py)


def _skill_files(library: Path) -> set[str]:
    return {str(p.relative_to(library / "skills")) for p in (library / "skills").glob("*/v*.py")}


def _sidecars(library: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in (library / "skills").glob("*/v*.json")]


def _planner_skill_lists(recording: Path) -> list[str]:
    """The 'Skills you can call' section of every planner prompt in a recording, in order."""
    lists = []
    for line in recording.read_text().splitlines():
        exchange = json.loads(line)
        if exchange.get("role") == "planner":
            prompt = exchange["messages"][-1]["content"]
            lists.append(prompt.split("## Skills you can call", 1)[1].split("\n## ", 1)[0])
    return lists


@pytest.fixture(scope="module")
def no_store_eval(tmp_path_factory) -> tuple[Path, dict, str]:
    work = tmp_path_factory.mktemp("eval_no_store")
    suite = work / "mini.toml"
    suite.write_text(SUITE)
    out_dir = work / "seed-only"
    # the README's ablation command: --no-store after the subcommand. The evaluation's parent runs in this
    # process (tests/inprocess.py: no interpreter importing rvlab and matplotlib again); its runs are children
    done = completed(["--home", str(work / "home"), "eval", "--suite", str(suite), "--library", "seed", "--no-store",
                      "--runs", str(RUNS), "--jobs", str(RUNS), "--retries", "2", "--llm", "scripted",
                      "--record", str(work / "rec.jsonl"), "--out", str(out_dir), "--json"], without_rvlab_settings())
    assert done.returncode == 0, done.stderr[-3000:]
    return out_dir, json.loads(done.stdout), done.stderr


@pytest.mark.timeout(1800)  # whichever runs first waits for the evaluation (slow on a busy machine)
def test_each_run_verifies_but_its_library_gains_no_skill(no_store_eval):
    out_dir, data, err = no_store_eval
    seeds = {str(p.relative_to(default_seed_dir())) for p in default_seed_dir().glob("*.py")}
    assert seeds, "no seed skills found to compare with"
    runs = data["eval"]["runs"]
    assert [(r["index"], r["exit_code"]) for r in runs] == [(i, 0) for i in range(1, RUNS + 1)]
    for r in runs:
        home = out_dir / f"run-{r['index']}"
        summary = json.loads((home / "stdout.json").read_text())
        verified = [t for t in summary["tasks"] if t["success"]]
        # not vacuous: tasks were verified, and storing each was refused because of --no-store
        assert verified, f"run {r['index']} verified no task, so it had nothing to store"
        log = (home / "stderr.log").read_text()
        assert log.count(NOT_STORED_NOTICE) == len(verified), log[-2000:]
        assert "stored skill " not in log
        sidecars = _sidecars(home / "library")
        assert [s["name"] for s in sidecars if s["provenance"]["source"] == "learned"] == []
        assert len({s["name"] for s in sidecars}) == len(_skill_files(home / "library"))  # one version each
        assert {f.split("/", 1)[0] for f in _skill_files(home / "library")} == {Path(s).stem for s in seeds}
        assert summary["store"] is False  # the run's own --json summary says it stored nothing
        [run_dir] = r["run_dirs"]
        recorded = json.loads((Path(run_dir) / "settings.json").read_text())
        assert recorded["settings"]["loop"]["store"] is False
        # each task met the starting library: no planner prompt offers anything but the seed skills
        lists = _planner_skill_lists(out_dir.parent / f"rec.run-{r['index']}.jsonl")
        assert len(lists) >= len(summary["tasks"])
        offered = {m for text in lists for m in re.findall(r"^- ([a-z][a-z0-9_]*)", text, re.M)}
        assert offered and offered <= {Path(s).stem for s in seeds}, offered


@pytest.mark.timeout(1800)  # whichever runs first waits for the evaluation (slow on a busy machine)
def test_the_plan_and_the_report_say_nothing_was_stored(no_store_eval):
    out_dir, data, err = no_store_eval
    plan = json.loads((out_dir / "eval.json").read_text())
    assert plan["store"] is False and plan["library"] == "seed"
    assert "--no-store" in plan["child_args"]
    assert all("--no-store" in command for command in plan["commands"])
    assert data["eval"]["store"] is False
    [only] = data["sets"]
    assert only["store"] is False and [r["store"] for r in only["runs"]] == [False] * RUNS
    assert json.loads((out_dir / "report.json").read_text())["sets"][0]["store"] is False
    md = (out_dir / "report.md").read_text()
    assert ("each run's library started from seed skills only and gained no skill: the runs verified skills but "
            "stored none (--no-store), so every task met it as it was.") in md
    assert "seed skills, nothing stored: " in md  # the per-task label
    assert md.count("nothing stored (--no-store: loop.store = false)") == RUNS  # the runs table's notes
    assert "gains no skill (--no-store" in err  # the first progress line


@pytest.mark.timeout(1800)  # whichever runs first waits for the evaluation (slow on a busy machine)
def test_a_report_of_one_no_store_run_says_it_stored_nothing(no_store_eval, tmp_path, capsys):
    out_dir, data, _ = no_store_eval
    run_dir = data["eval"]["runs"][0]["run_dirs"][0]  # a run directory alone: no eval.json to go by
    assert main(["report", run_dir, "--out", str(tmp_path / "r"), "--json"]) == 0
    [only] = json.loads(capsys.readouterr().out)["sets"]
    assert only["library"] is None and only["store"] is False and only["runs"][0]["store"] is False
    md = (tmp_path / "r" / "report.md").read_text()
    assert "Runs:\n\n- scripted: each run's library gained no skill: the runs verified skills but " \
           "stored none (--no-store)." in md
    assert "(none: --no-store, loop.store = false)" in md  # its "Skills stored" section


def test_an_eval_json_without_the_field_reads_as_stored(tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    (old / "eval.json").write_text(json.dumps({"runs": 1, "library": "seed", "suite": None, "outcomes": []}))
    info = read_eval_info(old)
    assert info is not None and info.store is True
    lines = origin_lines([RunSet("A", [], origin=info)])
    assert lines == ["- A: the curriculum; each run's library started from seed skills only."]

    new = tmp_path / "new"
    new.mkdir()
    (new / "eval.json").write_text(json.dumps({"runs": 1, "library": "seed", "suite": None, "store": False}))
    assert read_eval_info(new).store is False
    assert "gained no skill" in origin_lines([RunSet("B", [], origin=read_eval_info(new))])[0]
    # two evaluations that differ in storing are not one configuration
    assert shared_eval_info([old, new]) is None and shared_eval_info([new, new]) is not None


@pytest.mark.parametrize("argv, env", [
    (["eval", "--no-store"], {}),
    (["--no-store", "eval"], {}),  # before the subcommand means the same
    (["eval"], {"RVLAB_LOOP__STORE": "false"}),  # and so does the setting
])
def test_every_way_of_saying_no_store_reaches_the_plan_and_each_child(argv, env, tmp_path, monkeypatch, capsys):
    for name in [n for n in os.environ if n.startswith("RVLAB_")]:
        monkeypatch.delenv(name)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    plans = []

    def fake_run_eval(plan, err=None):  # nothing runs: the plan is what is looked at
        plans.append(plan)
        return []

    monkeypatch.setattr(evaluate, "run_eval", fake_run_eval)
    out = tmp_path / "e"
    assert main(["--home", str(tmp_path / "home"), *argv, "--runs", "2", "--llm", "scripted", "--out", str(out)]) == 1
    [plan] = plans
    assert plan.store is False
    assert all(plan.command(i).count("--no-store") == 1 for i in (1, 2))
    assert "gains no skill (--no-store" in capsys.readouterr().err


def test_without_no_store_the_children_store(tmp_path, monkeypatch):
    for name in [n for n in os.environ if n.startswith("RVLAB_")]:
        monkeypatch.delenv(name)
    plans = []
    monkeypatch.setattr(evaluate, "run_eval", lambda plan, err=None: plans.append(plan) or [])
    assert main(["--home", str(tmp_path / "home"), "eval", "--runs", "1", "--llm", "scripted",
                 "--out", str(tmp_path / "e")]) == 1
    [plan] = plans
    assert plan.store is True and "--no-store" not in plan.command(1)
