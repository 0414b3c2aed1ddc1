"""One fold of a run's events for the lab's Runs screen and `rvlab report` (rvlab.runs.fold.EventFold): what the
run recorded, text holding line separators included, reaches both, and both see the same tasks and attempts.

Why: the Runs screen had a fold of its own, and an event whose text held U+2028 disappeared from it but not
from the report. The run here is recorded by the real RunRecorder, read back by `load_run` (the Runs screen)
and by `rvlab report --json` (the report), and fed live event by event to a RunHistory (the lab's live view).
"""

from __future__ import annotations

import json
from pathlib import Path

from rvlab import events as ev
from rvlab.cli import main
from rvlab.loop.recorder import RunRecorder
from rvlab.runs.fold import fold_run
from rvlab.runs.rundir import RunDir
from rvlab.tui.history import RunHistory, load_run

SEPARATED = "first\u2028second\u0085third\u2029end"
"""Characters `str.splitlines` ends a line at, which json.dumps(ensure_ascii=False) writes raw."""


def _events() -> list[ev.Event]:
    return [ev.RunStarted(0, 0, "r1", "scripted", {"planner": "s"}, "tabletop", 0, {}),
            ev.ProposalReady(0, 0, {"name": "t0", "description": f"task {SEPARATED}", "difficulty": 1}),
            ev.LLMCalled(0, 0, "curriculum", "s", "scripted", 10, 5, 0.1),
            ev.LLMCalled(0, 1, "planner", "s", "scripted", 100, 50, 0.5),
            ev.CodeReady(0, 1, "code1", []),
            ev.ExecutionStarted(0, 1, "t0"),
            ev.LogLine(0, 1, f"log {SEPARATED}"),
            ev.ExecutionFinished(0, 1, {"ok": False, "ended": "raised", "wall_time_s": 1.5, "sim_time_s": 4.0,
                                        "error": {"type": "RuntimeError", "message": f"boom {SEPARATED}"},
                                        "logs": [f"log {SEPARATED}"]}),
            ev.VerdictReady(0, 1, {"success": False, "checks": []}),
            ev.LLMCalled(0, 2, "planner", "s", "scripted", 120, 40, 0.4),
            ev.CodeReady(0, 2, "code2", []),
            ev.ExecutionStarted(0, 2, "t0"),
            ev.ExecutionFinished(0, 2, {"ok": True, "ended": "returned", "wall_time_s": 2.0, "sim_time_s": 5.0}),
            ev.VerdictReady(0, 2, {"success": True, "checks": []}),
            ev.SkillStored(0, 2, "place_cube", 1),
            ev.ProposalReady(1, 0, {"name": "t1", "difficulty": 2}),
            ev.LLMCalled(1, 1, "planner", "s", "scripted", 80, 20, 0.3),
            ev.CodeReady(1, 1, "code3", []),
            ev.ExecutionStarted(1, 1, "t1"),
            ev.ExecutionFinished(1, 1, {"ok": False, "ended": "raised", "wall_time_s": 1.0, "sim_time_s": 2.0,
                                        "error": {"type": "ValueError", "message": f"bad {SEPARATED}"}}),
            ev.VerdictReady(1, 1, {"success": False, "checks": []}),
            ev.TaskFinished(1, 1, {"task_id": 1, "name": "t1", "success": False, "attempts": 1})]


def _record(tmp_path: Path) -> Path:
    rec = RunRecorder(tmp_path / "runs", "r1")
    rec.write_settings({"settings": {}, "backend": "scripted", "scene": "tabletop", "seed": 0, "run_id": "r1"})
    for event in _events():
        rec(event)
    rec.close()
    assert rec.problems == []
    return rec.dir


def test_text_with_line_separators_reaches_the_runs_screen_and_the_report(tmp_path, capsys):
    run = _record(tmp_path)
    history = load_run(run)
    t0, t1 = history.tasks[0], history.tasks[1]
    assert t0.description == f"task {SEPARATED}"
    assert t0.attempts[1].logs == [f"log {SEPARATED}"]
    assert t0.attempts[1].error == {"type": "RuntimeError", "message": f"boom {SEPARATED}"}
    assert t1.attempts[1].error["message"] == f"bad {SEPARATED}"

    assert main(["report", str(run), "--out", str(tmp_path / "report"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    (tasks,) = [r["tasks"] for s in data["sets"] for r in s["runs"]]
    assert [t["name"] for t in tasks] == ["t1"]  # t0 never finished: the run's interrupted task
    assert tasks[0]["failure"] == f"error: ValueError: bad {SEPARATED}"
    fold = fold_run(RunDir.load(run))
    assert fold.pending is not None and fold.pending.task_id == 0
    assert fold.pending.attempts[1].logs == [f"log {SEPARATED}"]
    assert fold.pending.attempts[1].failure() == f"error: RuntimeError: boom {SEPARATED}"


def test_the_runs_screen_live_and_loaded_and_the_report_fold_the_same_attempts(tmp_path):
    run = _record(tmp_path)
    loaded = load_run(run)
    live = RunHistory(live=True)
    for event in _events():
        live.add(json.loads(json.dumps(event.to_dict())))
    fold = fold_run(RunDir.load(run))
    for history in (loaded, live):
        assert sorted(history.tasks) == sorted(fold.records) == [0, 1]
        t0 = history.tasks[0]
        assert (t0.name, t0.difficulty, t0.tokens, t0.stored, t0.success) == ("t0", 1, 325, "place_cube@1", True)
        assert [(a.attempt, a.code, a.tokens, a.llm_calls, a.ended, a.exec_wall_s, a.success)
                for a in t0.attempts.values()] == [(1, "code1", 150, 1, "raised", 1.5, False),
                                                   (2, "code2", 160, 1, "returned", 2.0, True)]
        for tid, task in history.tasks.items():
            record = fold.records[tid]
            assert sorted(task.attempts) == sorted(record.attempts)
            assert task.tokens == record.spent()["prompt_tokens"] + record.spent()["completion_tokens"]
            assert [a.code for a in task.attempts.values()] == [record.attempts[n].code for n in sorted(record.attempts)]
        assert history.tasks[1].success is False and history.n_success == 1 and history.n_tasks == 2
