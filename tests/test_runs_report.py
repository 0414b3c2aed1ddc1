"""Reports from hand-written fixture runs (tests/fixtures/runs) match numbers computed by hand.

The fixtures (what each run did):
  set_a/run-1/runs/alpha  scripted, seed 0, retries 2, wall 60 s
    task 1 place_cube_at_spot  success on attempt 1; calls curriculum 100+20 (0.5 s), planner 200+50 (1 s),
                               critic 80+10 (0.25 s) = 460 tokens, 1.75 s; exec 2.0 s; agree; stores place_cube_at
    task 2 put_cube_in_box     attempt 1 fails (checks no, critic yes: disagree; reflection 90+30, 0.5 s),
                               attempt 2 succeeds (agree) = 6 calls, 920 tokens, 3.5 s; exec 1.5 + 2.5 s;
                               stores put_cube_in_box
    task 3 stack_two_cubes     attempt 1 rejected before running, attempt 2 fails (both say no: agree)
                               = 4 calls, 710 tokens, 2.75 s; exec 3.0 s
  set_a/run-2/runs/beta   scripted, seed 1, wall 30 s
    task 1 place_cube_at_spot  success on attempt 1, 460 tokens, exec 2.0 s; stores place_cube_direct (primitive)
    task 2 skipped (no valid proposal; curriculum 100+20): only summary.json knows it (no task_finished)
  set_b/run-1/runs/gamma  ollama qwen-x, seed 0, wall 20 s, no library kept (skill code read from attempts/)
    task 1 stack_two_cubes     success on attempt 1, 150+30, 300+100, 100+20 = 700 tokens, 7 s; exec 1.0 s;
                               the critic's reply was unusable, so no agreement either way
  Skills (lines of code): seeds pick_and_place_cube 10, move_to_position 6 (primitives, in both set-A
  libraries); learned place_cube_at 5 and put_cube_in_box 7 (both call pick_and_place_cube),
  place_cube_direct 8 (primitive), stack_cubes 4 (calls pick_and_place_cube).
"""

import json
import shutil
from pathlib import Path

import pytest

from rvlab.cli import main
from rvlab.runs.metrics import RunSet, run_metrics
from rvlab.runs.report import write_report
from rvlab.runs.rundir import RunDirError, expand_run_dirs

FIXTURES = Path(__file__).parent / "fixtures" / "runs"
SET_A = FIXTURES / "set_a"
SET_B = FIXTURES / "set_b"
ALPHA = SET_A / "run-1" / "runs" / "alpha"
BETA = SET_A / "run-2" / "runs" / "beta"
GAMMA = SET_B / "run-1" / "runs" / "gamma"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_expand_accepts_run_dirs_homes_and_eval_dirs():
    assert expand_run_dirs([ALPHA]) == [ALPHA]
    assert expand_run_dirs([SET_A / "run-1"]) == [ALPHA]  # a home
    assert expand_run_dirs([SET_A]) == [ALPHA, BETA]  # an eval directory of homes
    with pytest.raises(RunDirError, match="not a run directory"):
        expand_run_dirs([ALPHA / "attempts" / "000-1"])


def test_per_run_numbers_match_hand_computed():
    alpha = run_metrics(ALPHA).to_dict()
    assert (alpha["tasks_attempted"], alpha["tasks_completed"]) == (3, 2)
    assert alpha["success_rate"] == pytest.approx(2 / 3, abs=1e-4)
    assert alpha["first_attempt_rate"] == pytest.approx(1 / 3, abs=1e-4)
    assert alpha["mean_attempts"] == pytest.approx(5 / 3, abs=1e-3)
    assert alpha["tokens_total"] == 460 + 920 + 710
    assert alpha["mean_tokens_per_success"] == pytest.approx((460 + 920) / 2)
    assert alpha["llm_calls"] == 3 + 6 + 4
    assert alpha["llm_latency_s"] == pytest.approx(1.75 + 3.5 + 2.75)
    assert alpha["exec_wall_s"] == pytest.approx(2.0 + 4.0 + 3.0)
    assert (alpha["verdicts"], alpha["verdicts_comparable"], alpha["agreements"]) == (4, 4, 3)
    assert alpha["critic_agreement"] == pytest.approx(0.75)
    assert alpha["duration_s"] == 60.0 and alpha["seed"] == 0 and alpha["interrupted"] is None
    assert [t["name"] for t in alpha["tasks"]] == ["place_cube_at_spot", "put_cube_in_box", "stack_two_cubes"]
    assert [t["attempts"] for t in alpha["tasks"]] == [1, 2, 2]
    assert alpha["reuse"] == {"learned": 2, "composed": 2, "share_composed": 1.0, "composed_skills": 2,
                              "composed_loc_mean": 6.0, "primitive_skills": 2, "primitive_loc_mean": 8.0,
                              "reused": {"pick_and_place_cube": 2}, "distinct_reused": 1,
                              # both call only the seed skill: no learned skill calls a learned one; trees 2 deep
                              "composition": {"learned": 2, "composed": 0, "rate": 0.0, "max_depth": 2, "skills": []},
                              # two verified tasks, neither by a composed skill nor by one already stored
                              "solved_by_reuse": {"verified": 2, "by_composed_skill": 0, "by_existing_skill": 0,
                                                  "tasks": [], "directly": 0}}

    beta = run_metrics(BETA).to_dict()
    assert [t["skipped"] for t in beta["tasks"]] == [False, True]  # the skipped task comes from summary.json
    assert (beta["tasks_attempted"], beta["tasks_completed"], beta["tokens_total"]) == (1, 1, 580)
    assert beta["mean_tokens_per_success"] == 460.0
    assert beta["reuse"]["share_composed"] == 0.0 and beta["reuse"]["primitive_loc_mean"] == 8.0  # (8+10+6)/3

    gamma = run_metrics(GAMMA).to_dict()
    assert (gamma["backend"], gamma["model"]) == ("ollama", "qwen-x")
    assert gamma["critic_agreement"] is None and gamma["verdicts"] == 1 and gamma["verdicts_comparable"] == 0
    assert gamma["skills"][0]["found_in"] == "attempt" and gamma["skills"][0]["loc"] == 4


def test_aggregate_numbers_match_hand_computed():
    agg = RunSet.load(expand_run_dirs([SET_A])).aggregate()
    assert agg["runs"] == 2
    assert (agg["tasks_attempted"], agg["tasks_completed"]) == (4, 3)
    assert agg["success_rate"] == 0.75
    assert agg["mean_run_success"] == pytest.approx((2 / 3 + 1) / 2, abs=1e-4)
    assert agg["mean_attempts"] == 1.5  # (1 + 2 + 2 + 1) / 4
    assert agg["first_attempt_rate"] == 0.5  # 2 of 4
    assert agg["tokens_total"] == 2090 + 580
    assert agg["mean_tokens_per_success"] == pytest.approx((460 + 920 + 460) / 3, abs=0.01)
    assert agg["mean_duration_s"] == 45.0
    assert agg["critic_agreement"] == 0.8  # 4 of 5 verdicts
    reuse = agg["reuse"]
    assert (reuse["learned"], reuse["composed"]) == (3, 2)
    assert reuse["share_composed"] == pytest.approx(2 / 3, abs=1e-4)
    assert reuse["composed_loc_mean"] == 6.0  # (5 + 7) / 2
    assert reuse["primitive_skills"] == 3 and reuse["primitive_loc_mean"] == 8.0  # (8 + 10 + 6) / 3: seeds once


def test_report_files_markdown_and_plots(tmp_path):
    sets = [RunSet.load(expand_run_dirs([SET_A]), "A"), RunSet.load(expand_run_dirs([SET_B]), "B")]
    files = write_report(sets, tmp_path / "out")
    md = files.markdown.read_text()
    for heading in ("## Aggregate", "## Plots", "## Runs (A)", "## Runs (B)", "## Tasks per run", "## Definitions"):
        assert heading in md
    assert "| metric | A | B |" in md
    assert "| success rate | 75.0% | 100.0% |" in md
    assert "| mean per-run success | 83.3% | 100.0% |" in md
    assert "| mean attempts | 1.50 | 1.00 |" in md
    assert "| first-attempt success | 50.0% | 100.0% |" in md
    assert "| total tokens | 2670 | 700 |" in md
    assert "| mean tokens per successful task | 613.3 | 700.0 |" in md
    assert "| mean session duration (s) | 45.0 | 20.0 |" in md
    assert "| critic agreement (programmatic vs LLM) | 80.0% (4/5) | - (0/0) |" in md
    assert "| stored skills calling other skills | 66.7% (2/3) | 100.0% (1/1) |" in md
    assert "| mean lines of code, composed skills | 6.0 (n=2) | 4.0 (n=1) |" in md
    assert ("| 2 | put_cube_in_box | 2 | 2 | success | no | 6 | 920 | 3.50 | 4.00 | yes | yes | "
            "put_cube_in_box@1 |") in md
    assert "| 2 | (no valid proposal) | 0 | 0 | skipped |" in md
    assert set(files.plots) == {"success_rates", "per_run", "latency_vs_exec", "skills"}
    for name, path in files.plots.items():
        data = path.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 2000, name
        assert f"(plots/{path.name})" in md
    assert json.loads(files.json_path.read_text())["sets"][0]["aggregate"]["tokens_total"] == 2670


def test_report_command_json_and_compare(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["report", str(SET_A), "--compare", str(SET_B), "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [s["label"] for s in data["sets"]] == ["A: scripted", "B: ollama qwen-x"]
    assert [len(s["runs"]) for s in data["sets"]] == [2, 1]
    assert data["sets"][1]["aggregate"]["llm_latency_s"] == 7.0
    assert (out / "report.md").is_file() and len(list((out / "plots").glob("*.png"))) == 4


def test_report_command_text_default_out_and_bad_path(tmp_path, capsys):
    run = tmp_path / "alpha"
    shutil.copytree(ALPHA, run)
    assert main(["report", str(run)]) == 0
    text = capsys.readouterr().out
    assert "| tasks completed | 2 |" in text and f"report: {run / 'report' / 'report.md'}" in text
    assert (run / "report" / "plots" / "skills.png").stat().st_size > 0
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "no such directory" in capsys.readouterr().err


def test_runs_package_imports_no_ui_and_plots_lazily():
    import subprocess
    import sys

    code = ("import sys\n"
            "import rvlab.runs.commands, rvlab.runs.report, rvlab.runs.metrics, rvlab.runs.resume, rvlab.runs.plots\n"
            "import rvlab.runs.evaluate\n"
            "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in ('textual', 'rich', 'matplotlib'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_report_prints_a_runs_text_with_its_control_characters_escaped(tmp_path, capsys):
    # a task name and a model name as a model or a hand-edited run could write them
    run = tmp_path / "alpha"
    shutil.copytree(ALPHA, run)
    summary = json.loads((run / "summary.json").read_text())
    summary["model"] = "qwen\x1b]0;PWNED\x07"
    summary["tasks"][0]["name"] = "place\x1b[2J_cube"
    summary["tasks"][0]["failure"] = "failed \x1b[31mred\x1b[0m"
    (run / "summary.json").write_text(json.dumps(summary))
    assert main(["report", str(run)]) == 0
    captured = capsys.readouterr()
    assert "\x1b" not in captured.out + captured.err and "\x07" not in captured.out + captured.err
    assert "qwen\\x1b]0;PWNED\\x07" in captured.out  # shown, as visible escapes
