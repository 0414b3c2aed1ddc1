""""Done as meant" beside "verified": a suite's hidden judge evaluated on each task's recorded final world by
`rvlab eval --suite` and `rvlab report`, per task and overall, with the count of tasks verified but not done as
meant; and the judge reaches no request a run makes.

The fixture suite (tests/fixtures/words_fixture.toml) has one task whose given checks are what was meant, one
whose checks name the wrong cube (verified, not done as meant) and one in words only that no phrase rule knows
(critic-only: the scripted stand-in never verifies it). The LLM is the scripted backend, a labelled offline
stand-in, or the real Ollama client against the fake server: these tests are about the plumbing.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fake_ollama import FakeOllama
from inprocess import completed, without_rvlab_settings
from rvlab.cli import main
from rvlab.goals.observe import moved_to, seeded_observation
from rvlab.runs.fold import AttemptRecord, TaskRecord
from rvlab.runs.meant import Judge, judge_task, meant_counts, suite_judges
from rvlab.tasks.taskfile import load_task_file

FIXTURE = Path(__file__).parent / "fixtures" / "words_fixture.toml"
JUDGES = load_task_file(FIXTURE).judges
MEANT = suite_judges(FIXTURE)  # the same, with the layout each was written for
SECRETS = ("0.0437", "0.0291")  # the judges' tolerances: in no check, prompt or example of rvlab


def _eval(tmp: Path, llm: str, env_extra: dict[str, str] | None = None, *extra: str) -> tuple[Path, dict]:
    out_dir = tmp / f"eval-{llm}"
    # the evaluation's parent in this process (tests/inprocess.py); its run is a child, as the engine starts it
    done = completed(["--home", str(tmp / "home"), "eval", "--suite", str(FIXTURE), "--runs", "1", "--retries", "1",
                      "--llm", llm, *extra, "--out", str(out_dir), "--json"],
                     without_rvlab_settings() | (env_extra or {}))
    assert done.returncode == 0, done.stderr[-3000:]
    return out_dir, json.loads(done.stdout)


@pytest.fixture(scope="module")
def scripted_eval(tmp_path_factory) -> tuple[Path, dict, Path]:
    tmp = tmp_path_factory.mktemp("meant")
    out_dir, data = _eval(tmp, "scripted", None, "--record", str(tmp / "rec.jsonl"))
    return out_dir, data, tmp / "rec.run-1.jsonl"


@pytest.mark.timeout(900)  # whichever runs first waits for the evaluation (an rvlab child; slow on a busy machine)
def test_eval_shows_done_as_meant_beside_verified(scripted_eval):
    out_dir, data, _ = scripted_eval
    plan = json.loads((out_dir / "eval.json").read_text())
    assert plan["fixed_layout"] is True and "--seed" not in plan["commands"][0]  # judged: the layouts it names
    [only] = data["sets"]
    rows = {r["name"]: r for r in only["per_task"]}
    assert {n: (r["verified"], r["judged"], r["done_as_meant"], r["verified_not_meant"]) for n, r in rows.items()} == {
        "red_into_box": (1, 1, 1, 0),
        "green_into_box_wrong_checks": (1, 1, 0, 1),  # the checks named the wrong cube: verified, not meant
        "tidy_up_words_only": (0, 1, 0, 0),
    }
    agg = only["aggregate"]
    assert agg["done_as_meant"] == {"judged": 3, "cannot_say": 0, "done_as_meant": 1, "verified": 2,
                                    "verified_not_meant": 1, "rate": round(1 / 3, 4)}
    assert only["per_task_verified"] == {"verified": 2, "total": 3, "judged": 3, "done_as_meant": 1,
                                         "verified_not_meant": 1}
    assert agg["verified_by"] == {"checks": 2, "critic": 0}
    tasks = {t["name"]: t for t in only["runs"][0]["tasks"]}
    wrong = tasks["green_into_box_wrong_checks"]
    assert wrong["done_as_meant"] is False and any(f.startswith("in_box: cube_green") for f in wrong["judge_failed"])
    assert tasks["tidy_up_words_only"]["critic_only"] is True and tasks["tidy_up_words_only"]["success"] is False
    assert tasks["red_into_box"]["judge_failed"] == []

    md = (out_dir / "report.md").read_text()
    assert "| done as meant (hidden judge) | 33.3% (1/3) |" in md
    assert "| verified but not done as meant | 1 |" in md
    assert "| green_into_box_wrong_checks | 1/1 | 1.00 |" in md and "| 0/1 | 1 | - |" in md


@pytest.mark.timeout(900)  # whichever runs first waits for the evaluation (an rvlab child; slow on a busy machine)
def test_report_reads_the_same_figures_back(scripted_eval, tmp_path, capsys):
    out_dir, data, _ = scripted_eval
    assert main(["report", str(out_dir), "--out", str(tmp_path / "r"), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)["sets"][0]
    assert again["aggregate"]["done_as_meant"] == data["sets"][0]["aggregate"]["done_as_meant"]
    assert again["per_task"] == data["sets"][0]["per_task"]


@pytest.mark.timeout(900)  # whichever runs first waits for the evaluation (an rvlab child; slow on a busy machine)
def test_the_judge_reaches_no_request_and_no_record_of_the_run(scripted_eval):
    out_dir, _, recording = scripted_eval
    texts = [recording.read_text(encoding="utf-8")]
    [run_dir] = (out_dir / "run-1" / "runs").iterdir()
    texts += [p.read_text(encoding="utf-8") for p in run_dir.rglob("*") if p.is_file()]
    assert "tidy" in texts[0]  # the words-only task's words did reach the model
    for text in texts:
        for secret in SECRETS:
            assert secret not in text


@pytest.mark.timeout(900)  # an evaluation with an rvlab child (slow on a busy machine)
def test_no_judge_text_in_any_request_to_an_ollama_server(tmp_path):
    with FakeOllama() as fake:
        _eval(tmp_path, "ollama", {"OLLAMA_HOST": fake.url})
        bodies = [json.dumps(r.body) for r in fake.chat_requests()]
        assert fake.errors == []
    assert bodies and any("make the table look tidy" in b for b in bodies)  # the words were asked about
    for body in bodies:
        for secret in SECRETS:
            assert secret not in body
        for judge in JUDGES.values():
            for check in judge:
                assert json.dumps(check) not in body


# ------------------------------------------------------------------------------------- judge_task alone

def _record(*results: dict) -> TaskRecord:
    record = TaskRecord(0)
    for n, result in enumerate(results, 1):
        record.attempts[n] = AttemptRecord(n, started=True, result=result)
    return record


def test_the_judge_reads_the_first_start_and_the_last_final_world():
    start = seeded_observation("tabletop", None)
    boxed = moved_to(start, {"cube_red": [0.50, 0.27, 0.025]})
    judge = MEANT["red_into_box"]
    assert judge_task(judge, _record({"pre": start, "post": boxed})).done is True
    # a first attempt that knocked cube_blue, a second (from a reset world) that did it right
    knocked = moved_to(start, {"cube_blue": [0.40, 0.10, 0.025]})
    assert judge_task(judge, _record({"pre": start, "post": knocked}, {"pre": start, "post": boxed})).done is True
    # the last attempt's world is what counts: a right first attempt and a wrong last one is not done as meant
    last_wrong = judge_task(judge, _record({"pre": start, "post": boxed}, {"pre": start, "post": knocked}))
    assert last_wrong.done is False and len(last_wrong.failed) == 2
    # an attempt rejected before running has no observations: the one that ran decides
    assert judge_task(judge, _record({"pre": start, "post": boxed}, {})).done is True


def test_nothing_ran_is_not_done_and_a_judge_that_fits_no_scene_cannot_say():
    assert judge_task(MEANT["red_into_box"], _record()).to_dict() == {
        "done_as_meant": False, "judge_failed": [], "judge_problem": "nothing ran"}
    start = seeded_observation("six_cubes", None)
    unknown = judge_task(Judge([{"check": "in_box", "obj": "cube_grey"}], "six_cubes"),
                         _record({"pre": start, "post": start}))
    assert unknown.done is None and "cube_grey" in unknown.problem
    tasks = [{"name": "a", "success": True, "done_as_meant": None}, {"name": "b", "success": True},
             {"name": "c", "success": True, "done_as_meant": False}]
    assert meant_counts(tasks) == {"judged": 1, "cannot_say": 1, "done_as_meant": 0, "verified": 1,
                                   "verified_not_meant": 1}


def test_a_task_that_started_on_another_layout_is_not_judged_on_it():
    """A judge names spots and objects on the layout its file names: on a seeded layout it cannot say."""
    seeded = seeded_observation("tabletop", 3)
    boxed = moved_to(seeded, {"cube_red": list(seeded["box"]["position"][:2]) + [0.025]})
    other = judge_task(MEANT["red_into_box"], _record({"pre": seeded, "post": boxed}))
    assert other.done is None and "another layout" in other.problem and "fixed layout" in other.problem
    written_for = Judge(MEANT["red_into_box"].checks, "tabletop", 3)
    assert judge_task(written_for, _record({"pre": seeded, "post": boxed})).done is True


# ------------------------------------------------------------------------------------- bad judges

def test_a_judge_that_fits_no_scene_is_one_line_before_any_run(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(FIXTURE.read_text().replace('obj = "cube_blue", tol = 0.0291', 'obj = "cube_grey", tol = 0.0291'))
    assert main(["--home", str(tmp_path / "home"), "eval", "--suite", str(bad), "--runs", "1", "--llm", "scripted",
                 "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rvlab: error: --suite: ") and "\n" not in err
    assert f"{bad}: tasks[2] (tidy_up_words_only).judge: " in err and "unknown object 'cube_grey'" in err
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("judge", ['"in the box"', "[]", '[1, 2]'])
def test_a_judge_that_is_no_list_of_checks_names_the_field(tmp_path, judge):
    from rvlab.tasks.taskfile import TaskFileError

    path = tmp_path / "t.toml"
    path.write_text(f'[[tasks]]\nname = "abc"\ndescription = "put it away"\njudge = {judge}\n')
    with pytest.raises(TaskFileError, match=r"t\.toml: tasks\[0\] \(abc\)\.judge: must be a non-empty list of check"):
        load_task_file(path)
