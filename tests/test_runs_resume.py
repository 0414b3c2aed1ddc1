"""Resume: a run directory read back after a crash, and `rvlab --auto --resume` after a real one.

The unit tests cut a hand-written fixture run (tests/fixtures/runs/set_a/run-1/runs/alpha, described in
test_runs_report.py) where a crash would have cut it; the end-to-end test kills a real session with
os._exit right after an `execution_started` event and resumes it with the scripted backend.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from inprocess import completed, without_rvlab_settings

from rvlab.config import load_settings
from rvlab.loop.recorder import read_jsonl
from rvlab.runs.resume import ResumeError, plan_resume, resumed_settings
from rvlab.runs.rundir import RunDir

ALPHA_HOME = Path(__file__).parent / "fixtures" / "runs" / "set_a" / "run-1"


def _cut(tmp_path, stop) -> RunDir:
    """A copy of alpha whose events end at (and include) the first event `stop` accepts, with the
    summary.json the loop would have written by then (tasks finished before the cut)."""
    home = tmp_path / "home"
    shutil.copytree(ALPHA_HOME, home)
    run = home / "runs" / "alpha"
    events = read_jsonl(run / "events.jsonl")
    cut = next(i for i, e in enumerate(events) if stop(e)) + 1
    kept = events[:cut]
    (run / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in kept))
    done = {e["task_id"] for e in kept if e["kind"] == "task_finished"}
    summary = json.loads((run / "summary.json").read_text())
    summary["tasks"] = [t for t in summary["tasks"] if t["task_id"] in done]
    (run / "summary.json").write_text(json.dumps(summary))
    return RunDir.load(run)


def _at(kind, task, attempt=None):
    return lambda e: e["kind"] == kind and e["task_id"] == task and (attempt is None or e["attempt"] == attempt)


def _plan(run):
    return plan_resume(run, resumed_settings(run))


def test_half_finished_attempt_is_rerun_with_what_was_spent_and_learned(tmp_path):
    run = _cut(tmp_path, _at("execution_started", 1, 2))
    plan = _plan(run)
    assert [t.name for t in plan.tasks] == ["place_cube_at_spot"]
    assert plan.memory.completed == ["place_cube_at_spot"] and plan.memory.failed == []
    assert plan.next_task_id == 1 and plan.total_tasks == 3 and plan.remaining == 2
    point = plan.point
    assert point.task_id == 1 and point.proposal["name"] == "put_cube_in_box"
    assert point.next_attempt == 2 and not point.decided
    s = point.stats
    # curriculum, planner, critic, reflection (attempt 1) and the planner call of the interrupted attempt 2
    assert (s.llm_calls, s.prompt_tokens, s.completion_tokens) == (5, 100 + 200 + 80 + 90 + 200, 20 + 50 + 10 + 30 + 50)
    assert s.llm_latency_s == pytest.approx(0.5 + 1.0 + 0.25 + 0.5 + 1.0)
    assert (s.attempts, s.exec_wall_s, s.disagreements, s.success) == (1, 1.5, 1, False)
    assert len(point.feedback) == 1
    assert "Attempt 1 failed" in point.feedback[0] and "released before reaching the target" in point.feedback[0]
    assert "near_xy: outside tol" in point.feedback[0]
    assert plan.wall_offset_s > 0
    assert "re-runs attempt 2" in plan.describe()


def test_outcome_recorded_but_task_not_closed_is_not_rerun(tmp_path):
    plan = _plan(_cut(tmp_path, _at("skill_stored", 1)))
    point = plan.point
    assert point.decided and point.next_attempt == 3
    stats = point.stats
    assert (stats.success, stats.first_attempt_success, stats.skill) == (True, False, "put_cube_in_box@1")
    assert point.stats.attempts == 2


def test_success_verdict_without_the_stored_skill_is_rerun(tmp_path):
    point = _plan(_cut(tmp_path, _at("verdict_ready", 1, 2))).point
    assert point.next_attempt == 2 and not point.decided


def test_rejected_code_counts_as_an_attempt_and_last_failure_decides(tmp_path):
    point = _plan(_cut(tmp_path, _at("code_ready", 2, 1))).point
    assert point.next_attempt == 2 and "rejected before running" in point.feedback[0]
    plan = _plan(_cut(tmp_path / "b", _at("verdict_ready", 2, 2)))
    assert plan.memory.completed == ["place_cube_at_spot", "put_cube_in_box"]
    assert plan.point.decided and plan.point.stats.ended == "failed" and plan.remaining == 1


def test_unapproved_proposal_is_proposed_again_and_torn_line_ignored(tmp_path):
    run = _cut(tmp_path, _at("proposal_ready", 1))
    (run.path / "attempts" / "001-0" / "task.json").unlink()
    with open(run.path / "events.jsonl", "a") as fh:
        fh.write('{"task_id": 1, "attempt": 0, "kind": "state_ch')  # the line being written at the crash
    run = RunDir.load(run.path)
    point = _plan(run).point
    assert point.proposal is None and point.stats.llm_calls == 1  # the curriculum call stays counted
    # the recorder ends the torn line before appending, so the next segment's first line survives
    from rvlab.loop.recorder import RunRecorder

    rec = RunRecorder(run.path.parent, run.path.name, resume=True)
    rec.events.write({"kind": "notice", "task_id": 1, "attempt": 0, "level": "info", "text": "after"})
    rec.close()
    assert read_jsonl(run.path / "events.jsonl")[-1]["text"] == "after"


def test_resumed_settings_take_the_recorded_run_and_flags_on_top(tmp_path):
    run = RunDir.load(ALPHA_HOME / "runs" / "alpha")
    s = resumed_settings(run)
    assert (s.llm.backend, s.sim.seed, s.loop.retries, s.loop.tasks) == ("scripted", 0, 2, 3)
    s = resumed_settings(run, overrides={"loop.tasks": 5, "sim.seed": None, "loop.retries": 4})
    assert (s.loop.tasks, s.sim.seed, s.loop.retries) == (5, 0, 4)
    # a run that started on `auto` resumes on what auto chose; masked secrets come from the current settings
    data = json.loads((run.path / "settings.json").read_text())
    data["settings"]["llm"].update(backend="auto", openai_api_key="***")
    data["backend"] = "openai"
    copy = tmp_path / "run"
    copy.mkdir()
    (copy / "settings.json").write_text(json.dumps(data))
    current = load_settings({"llm.openai_api_key": "sk-now"}, environ={}, path=Path(os.devnull))
    s = resumed_settings(RunDir.load(copy), current)
    assert (s.llm.backend, s.llm.openai_api_key) == ("openai", "sk-now")
    (copy / "settings.json").unlink()
    with pytest.raises(ResumeError, match="settings.json"):
        resumed_settings(RunDir.load(copy))


CRASH = """
import os, sys
from pathlib import Path
from rvlab import events as ev
from rvlab.approval import AutoApproval
from rvlab.config import load_settings
from rvlab.loop import build_session

settings = load_settings({"home": sys.argv[1], "llm.backend": "scripted", "llm.scripted_faults": "bug_first",
                          "loop.tasks": 2, "sim.seed": 3}, environ={}, path=Path(os.devnull))

def emit(event):
    if isinstance(event, ev.ExecutionStarted) and (event.task_id, event.attempt) == (1, 2):
        os._exit(137)  # a hard crash mid-attempt: no finally, no summary, nothing closed

build_session(settings, emit, AutoApproval()).loop.run(2)
"""


def test_resume_after_a_crash_mid_attempt_loses_nothing(tmp_path):
    home = tmp_path / "home"
    env = {k: v for k, v in os.environ.items() if not k.startswith("RVLAB_")}
    crashed = subprocess.run([sys.executable, "-c", CRASH, str(home)], capture_output=True, text=True, timeout=300,
                             env=env)
    assert crashed.returncode == 137, crashed.stderr[-2000:]
    [run_dir] = list((home / "runs").iterdir())
    before = read_jsonl(run_dir / "events.jsonl")
    assert before[-1]["kind"] == "execution_started" and (before[-1]["task_id"], before[-1]["attempt"]) == (1, 2)
    task1_before = next(e["summary"] for e in before if e["kind"] == "task_finished")
    proposal_before = [e["proposal"] for e in before if e["kind"] == "proposal_ready" and e["task_id"] == 1]
    spent_before = [e for e in before if e["kind"] == "llm_called" and e["task_id"] == 1]
    assert len(spent_before) == 3  # curriculum; attempt 1: planner (code rejected: bug_first); attempt 2: planner
    assert len(json.loads((run_dir / "summary.json").read_text())["tasks"]) == 1

    # no --tasks, --seed or fault flags: the run's own settings.json says 2 tasks, seed 3, bug_first
    # the resume runs in this process (tests/inprocess.py): the crash above is the one that needs a process
    out = completed(["--auto", "--llm", "scripted", "--json", "--resume", str(run_dir)], without_rvlab_settings())
    assert out.returncode == 0, out.stderr[-3000:]
    assert "re-runs attempt 2" in out.stderr
    summary = json.loads(out.stdout)
    assert summary["run_id"] == run_dir.name and list((home / "runs").iterdir()) == [run_dir]
    first, second = summary["tasks"]
    assert {k: first[k] for k in ("name", "success", "attempts", "llm_calls", "prompt_tokens", "skill")} == \
        {k: task1_before[k] for k in ("name", "success", "attempts", "llm_calls", "prompt_tokens", "skill")}
    assert second["name"] == proposal_before[-1]["name"] and len(proposal_before) == 1
    # the interrupted attempt 2 was re-run once, with attempt 1's feedback (else bug_first would strike again)
    assert second["success"] and second["attempts"] == 2 and not second["first_attempt_success"]
    assert second["llm_calls"] == len(spent_before) + 1  # + the re-run's planner (its checks decide: no critic)
    assert second["prompt_tokens"] >= sum(e["prompt_tokens"] for e in spent_before)
    assert summary["tokens_total"] == sum(t["prompt_tokens"] + t["completion_tokens"] for t in summary["tasks"])

    after = read_jsonl(run_dir / "events.jsonl")
    assert after[:len(before)] == before  # appended, nothing rewritten
    assert [e["kind"] for e in after].count("run_started") == 2
    resumed = after[len(before):]
    assert not any(e["kind"] == "llm_called" and e["role"] == "curriculum" for e in resumed)  # not re-proposed
    assert [(e["task_id"], e["attempt"]) for e in resumed if e["kind"] == "execution_finished"] == [(1, 2)]
    settings = json.loads((run_dir / "settings.json").read_text())
    assert settings["seed"] == 3 and settings["settings"]["llm"]["scripted_faults"] == "bug_first"
    for part in ("code.py", "result.json", "verdict.json", "logs.txt", "pre.json", "post.json"):
        assert (run_dir / "attempts" / "001-2" / part).is_file(), part
    assert json.loads((run_dir / "attempts" / "001-0" / "task.json").read_text())["name"] == second["name"]
    stored = sorted(p.parent.name + "/" + p.name for p in (home / "library" / "skills").glob("*/v*.py"))
    for ref in (first["skill"], second["skill"]):
        name, version = ref.split("@")
        assert f"{name}/v{version}.py" in stored
    assert not any(p.endswith("/v2.py") for p in stored)  # nothing stored twice

    # resuming a finished run runs nothing and keeps the numbers
    again = completed(["--auto", "--llm", "scripted", "--json", "--resume", str(run_dir)], without_rvlab_settings())
    assert again.returncode == 0, again.stderr[-2000:]
    assert "nothing left to run" in again.stderr
    assert json.loads(again.stdout)["tasks"] == summary["tasks"]


def test_resume_of_something_that_is_not_a_run_fails_clearly(tmp_path, capsys):
    from rvlab.cli import main

    assert main(["--auto", "--llm", "scripted", "--home", str(tmp_path), "--resume", str(tmp_path / "nope")]) == 2
    assert "no such run directory" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["--auto", "--llm", "scripted", "--home", str(tmp_path), "--resume", str(tmp_path / "empty")]) == 2
    assert "empty run directory" in capsys.readouterr().err


def test_a_resumed_run_records_its_llm_exchanges_beside_the_recording_never_over_it(tmp_path):
    run = RunDir.load(ALPHA_HOME / "runs" / "alpha")
    data = json.loads((run.path / "settings.json").read_text())
    recording = tmp_path / "session.jsonl"
    data["settings"]["llm"]["record"] = str(recording)
    copy = tmp_path / "run"
    copy.mkdir()
    (copy / "settings.json").write_text(json.dumps(data))
    assert resumed_settings(RunDir.load(copy)).llm.record == str(recording)  # nothing recorded yet: that file
    recording.write_text('{"kind": "header"}\n')
    assert resumed_settings(RunDir.load(copy)).llm.record == str(tmp_path / "session.resumed-1.jsonl")
    (tmp_path / "session.resumed-1.jsonl").write_text('{"kind": "header"}\n')
    assert resumed_settings(RunDir.load(copy)).llm.record == str(tmp_path / "session.resumed-2.jsonl")
    assert recording.read_text() == '{"kind": "header"}\n'
