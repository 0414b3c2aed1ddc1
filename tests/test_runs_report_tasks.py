"""Per-task tables of a report (runs that ran a suite), from the hand-written fixture runs.

The fixtures are described in tests/test_runs_report.py. What matters here, per task name:
  set A (alpha, beta): place_cube_at_spot verified in both runs (1 attempt, 460 tokens each);
    put_cube_in_box verified in alpha (2 attempts, 920 tokens); stack_two_cubes failed in alpha
    (2 attempts, 710 tokens; its last attempt failed the check `near_xy: outside tol`); beta's second task
    was skipped (no valid proposal).
  set B (gamma): stack_two_cubes verified (1 attempt, 700 tokens).
The fixtures predate the summary's `failure` field, so the reason is read from the events.
"""

import json
from pathlib import Path

import pytest

from rvlab.runs.metrics import RunSet, task_labels
from rvlab.runs.plots import plot_per_task
from rvlab.runs.report import per_task_table, verified_line, write_report
from rvlab.runs.rundir import EvalInfo, expand_run_dirs, read_eval_info, shared_eval_info

FIXTURES = Path(__file__).parent / "fixtures" / "runs"
SET_A = FIXTURES / "set_a"
SET_B = FIXTURES / "set_b"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SUITE = {"name": "mini", "path": "/suites/mini.toml"}


def _set(path: Path, origin: EvalInfo | None) -> RunSet:
    return RunSet.load(expand_run_dirs([path]), sources=[path], origin=origin)


@pytest.fixture
def sets() -> list[RunSet]:
    return [_set(SET_A, EvalInfo(SET_A, library="seed", suite=SUITE)),
            _set(SET_B, EvalInfo(SET_B, library="/data/learned/library", suite=SUITE))]


def test_per_task_rows_match_hand_computed(sets):
    rows = {r.name: r for r in sets[0].per_task()}
    assert list(rows) == ["place_cube_at_spot", "put_cube_in_box", "stack_two_cubes", "(no valid proposal)"]
    place, box, stack, skipped = rows.values()
    assert (place.runs, place.verified, place.mean_attempts, place.mean_tokens) == (2, 2, 1.0, 460.0)
    assert (box.runs, box.verified, box.mean_attempts, box.mean_tokens) == (1, 1, 2.0, 920.0)
    assert (stack.runs, stack.verified, stack.mean_attempts, stack.mean_tokens) == (1, 0, 2.0, 710.0)
    assert stack.failures == {"failed checks: near_xy: outside tol": 1}  # the last attempt's failed check
    assert place.failures == {} and skipped.failures == {"skipped (no_proposal)": 1}
    [gamma] = sets[1].per_task()
    assert (gamma.name, gamma.runs, gamma.verified, gamma.failures) == ("stack_two_cubes", 1, 1, {})


def test_labels_come_from_the_starting_library_else_the_directories(sets):
    assert task_labels(sets) == ["seed skills", "library learned/library"]
    plain = [_set(SET_A, None), _set(SET_B, None)]
    assert task_labels(plain) == ["set_a", "set_b"]
    alike = [_set(SET_A, EvalInfo(SET_A, library="seed")), _set(SET_B, EvalInfo(SET_B, library="seed"))]
    assert task_labels(alike) == [s.label for s in alike]  # two "seed skills" would not tell them apart


def test_compare_table_and_overall_line(sets):
    assert verified_line(sets) == "seed skills: 3/5 verified vs library learned/library: 1/1 (task runs)"
    table = per_task_table(sets)
    assert table.splitlines()[0] == (
        "| task | verified (runs): seed skills | verified (runs): library learned/library "
        "| mean attempts: seed skills | mean attempts: library learned/library "
        "| mean tokens: seed skills | mean tokens: library learned/library "
        "| why it failed: seed skills | why it failed: library learned/library |")
    assert "| stack_two_cubes | 0/1 | 1/1 | 2.00 | 1.00 | 710 | 700 | failed checks: near_xy: outside tol | - |" \
        in table
    assert "| put_cube_in_box | 1/1 | - | 2.00 | - | 920 | - | - | - |" in table  # B never ran it


def test_report_files_carry_the_per_task_section_and_plot(sets, tmp_path):
    files = write_report(sets, tmp_path / "out")
    md = files.markdown.read_text()
    assert "## Per task" in md and "seed skills: 3/5 verified vs library learned/library: 1/1" in md
    assert "- scripted: suite **mini** (/suites/mini.toml); each run's library started from seed " \
           "skills only." in md
    assert "started from a copy of /data/learned/library (library learned/library)." in md
    assert files.plots["per_task"].read_bytes().startswith(PNG_MAGIC) and "(plots/per_task.png)" in md
    data = json.loads(files.json_path.read_text())
    a, b = data["sets"]
    assert (a["library"], a["suite"], a["per_task_verified"]) == ("seed", SUITE, {"verified": 3, "total": 5})
    stack = next(r for r in a["per_task"] if r["name"] == "stack_two_cubes")
    assert stack == {"name": "stack_two_cubes", "runs": 1, "verified": 0, "verified_share": 0.0,
                     "mean_attempts": 2.0, "mean_tokens": 710.0,
                     "failures": {"failed checks: near_xy: outside tol": 1}}
    assert b["per_task"][0]["verified_share"] == 1.0
    # the per-run task rows say why each task failed too
    alpha_tasks = a["runs"][0]["tasks"]
    assert [t["failure"] for t in alpha_tasks] == ["", "", "failed checks: near_xy: outside tol"]


def test_curriculum_runs_get_no_per_task_section(tmp_path):
    files = write_report([_set(SET_A, None)], tmp_path / "out")
    assert "## Per task" not in files.markdown.read_text() and "per_task" not in files.plots
    assert "per_task" not in json.loads(files.json_path.read_text())["sets"][0]


def test_per_task_plot_without_tasks_still_draws(tmp_path):
    empty = RunSet("nothing", [], origin=EvalInfo(tmp_path, library="seed", suite=SUITE))
    assert empty.named_tasks and empty.per_task() == []
    path = plot_per_task([empty], tmp_path / "per_task.png")  # says "no data" rather than failing
    assert path.read_bytes().startswith(PNG_MAGIC)
    assert per_task_table([empty]) == "(no finished tasks)"


def test_eval_info_is_read_from_eval_json(tmp_path):
    for name, library in (("one", "seed"), ("two", "seed"), ("three", "/x/library")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "eval.json").write_text(json.dumps({"runs": 1, "library": library, "suite": SUITE}))
    assert read_eval_info(tmp_path / "one") == EvalInfo(tmp_path / "one", "seed", SUITE)
    assert read_eval_info(SET_A) is None  # the fixtures predate eval.json
    assert shared_eval_info([tmp_path / "one", tmp_path / "two"]).library == "seed"
    assert shared_eval_info([tmp_path / "one", tmp_path / "three"]) is None  # mixed starting libraries
