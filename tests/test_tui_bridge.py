"""The lab's plumbing without a screen: the person as approval policy, event coalescing, the run history fold,
half-block conversion, error descriptions, settings file writing."""

from __future__ import annotations

import json
import threading
import time
import tomllib

import numpy as np
import pytest

from rvlab import events as ev
from rvlab.approval import CodeDecision, ProposalDecision, StoreDecision, VerdictDecision
from rvlab.tui.bridge import EventPump, PersonApproval
from rvlab.tui.errors import describe, sandbox_problem
from rvlab.tui.history import RunHistory, load_run
from rvlab.tui.render import FrameRenderer, image_to_strips
from rvlab.tui.settings_file import dumps, merge, save


def _in_thread(fn):
    box = {}
    t = threading.Thread(target=lambda: box.setdefault("value", fn()), daemon=True)
    t.start()
    return t, box


def test_policy_blocks_until_the_person_answers():
    asked = []
    policy = PersonApproval(asked.append)
    t, box = _in_thread(lambda: policy.review_proposal(1, {"name": "x"}))
    deadline = time.monotonic() + 2
    while not asked and time.monotonic() < deadline:
        time.sleep(0.01)
    assert asked and asked[0].kind == "proposal" and asked[0].payload["proposal"] == {"name": "x"}
    assert t.is_alive()  # still waiting for the person
    assert policy.answer(ProposalDecision("approve")) is True
    t.join(2)
    assert box["value"] == ProposalDecision("approve")
    assert policy.answer(ProposalDecision("approve")) is False  # nothing pending any more


def test_cancel_unblocks_with_stop_and_later_questions_stop_at_once():
    asked = threading.Event()
    policy = PersonApproval(lambda r: asked.set())
    t, box = _in_thread(lambda: policy.review_code(1, 2, "code", []))
    assert asked.wait(2)  # the question is pending
    policy.cancel()
    t.join(2)
    assert box["value"] == CodeDecision("stop")
    assert policy.review_verdict(1, 2, {}) == VerdictDecision("stop")
    assert policy.review_store(1, "n", "d") == StoreDecision("skip")
    policy.reset()
    assert not policy.cancelled


def test_pump_posts_events_in_order_and_coalesces_tokens_and_frames():
    posted, token_posts, frames = [], [], []
    pump = EventPump(posted.append, lambda: token_posts.append(1), frames.append)
    pump(ev.StateChanged(1, 0, "proposing"))
    for piece in ("a", "b", "c"):
        pump(ev.TokenStreamed(1, 1, "planner", piece))
    pump(ev.TokenStreamed(1, 1, "critic", "z"))
    pump(ev.Frame(1, 1, {"objects": {}}))
    pump(ev.CodeReady(1, 1, "code", []))
    assert [e.kind for e in posted] == ["state_changed", "code_ready"]
    assert token_posts == [1]  # one message however many tokens
    assert pump.drain_tokens() == [("planner", "abc"), ("critic", "z")]
    assert frames == [{"objects": {}}]
    pump(ev.TokenStreamed(1, 1, "planner", "d"))
    assert token_posts == [1, 1]
    pump.close()
    pump(ev.StateChanged(1, 0, "x"))
    assert len(posted) == 2


def test_history_folds_a_run():
    h = RunHistory()
    for e in [ev.RunStarted(0, 0, "r1", "scripted", {"planner": "s"}, "tabletop", None, {}),
              ev.ProposalReady(0, 0, {"name": "t0", "difficulty": 2}),
              ev.LLMCalled(0, 0, "curriculum", "s", "scripted", 10, 5, 0.1),
              ev.LLMCalled(0, 1, "planner", "s", "scripted", 100, 50, 0.5),
              ev.CodeReady(0, 1, "code1", []),
              ev.LogLine(0, 1, "hello"),
              ev.ExecutionFinished(0, 1, {"wall_time_s": 1.5, "sim_time_s": 5.0, "ended": "returned", "ok": True}),
              ev.VerdictReady(0, 1, {"success": False}),
              ev.CodeReady(0, 2, "code2", []),
              ev.VerdictReady(0, 2, {"success": True}),
              ev.SkillStored(0, 2, "t0", 1),
              ev.TaskFinished(0, 2, {"success": True})]:
        h.add(e.to_dict())
    task = h.tasks[0]
    assert (task.name, task.difficulty, task.tokens, task.success, task.stored) == ("t0", 2, 165, True, "t0@1")
    assert task.attempts[1].tokens == 150 and task.attempts[1].logs == ["hello"] and task.attempts[1].success is False
    assert task.attempts[1].exec_wall_s == 1.5 and task.attempts[2].code == "code2"
    assert h.success_series() == [1.0] and h.tokens_series() == [165.0]


def test_load_run_reads_events_and_tolerates_a_torn_line(tmp_path):
    run = tmp_path / "r1"
    (run / "attempts" / "000-1").mkdir(parents=True)
    lines = [ev.ProposalReady(0, 0, {"name": "t0"}).to_dict(), ev.VerdictReady(0, 1, {"success": True}).to_dict()]
    import json

    (run / "events.jsonl").write_text("\n".join(json.dumps(x) for x in lines) + '\n{"kind": "tor')
    (run / "attempts" / "000-1" / "code.py").write_text("print(1)\n")
    h = load_run(run)
    assert h.tasks[0].name == "t0" and h.tasks[0].attempts[1].code == "print(1)\n"



def test_a_past_runs_event_with_a_line_separator_in_its_text_is_not_lost(tmp_path):
    """The Runs screen reads events as the report does (one reader): U+2028 and U+0085 in a skill's log line or
    a model's text stay inside their event (json.dumps writes them raw, and str.splitlines would cut there)."""
    from rvlab.runs.fold import fold_run
    from rvlab.runs.rundir import RunDir

    run = tmp_path / "r1"
    (run / "attempts").mkdir(parents=True)
    lines = [ev.ProposalReady(0, 0, {"name": "t0", "description": "a\u2028b\u0085c"}).to_dict(),
             ev.TaskFinished(0, 0, {"name": "t0", "success": True}).to_dict(),
             ev.ProposalReady(1, 0, {"name": "t1"}).to_dict()]
    (run / "events.jsonl").write_text("".join(json.dumps(line, ensure_ascii=False) + "\n" for line in lines),
                                      encoding="utf-8")
    h = load_run(run)
    assert sorted(h.tasks) == [0, 1] and h.tasks[0].description == "a\u2028b\u0085c"
    assert sorted(fold_run(RunDir.load(run)).records) == sorted(h.tasks)  # the report's fold sees the same tasks

def test_a_past_run_names_the_task_that_ran_not_the_proposal(tmp_path):
    # the person typed their own task (t) over the curriculum's proposal: task.json holds what ran
    run = tmp_path / "r1"
    (run / "attempts" / "000-0").mkdir(parents=True)
    (run / "attempts" / "000-0" / "task.json").write_text(json.dumps({"name": "my_typed_task",
                                                                        "description": "what I typed"}))
    lines = [ev.ProposalReady(0, 0, {"name": "curriculum_idea"}).to_dict(),
             ev.ProposalReady(1, 0, {"name": "second_idea"}).to_dict(),
             ev.TaskFinished(1, 0, {"name": "second_as_run", "success": False}).to_dict()]
    (run / "events.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    h = load_run(run)
    assert h.tasks[0].name == "my_typed_task" and h.tasks[0].description == "what I typed"
    assert h.tasks[1].name == "second_as_run"  # the loop's own name in task_finished, without task.json


def test_half_blocks_two_pixel_rows_per_line():
    img = np.zeros((4, 3, 3), dtype=np.uint8)
    img[0, :] = (255, 0, 0)  # row 0 red, row 1 green: line 0 is red over green
    img[1, :] = (0, 255, 0)
    img[2, 0] = (0, 0, 255)
    strips = image_to_strips(img)
    assert len(strips) == 2 and all(s.cell_length == 3 for s in strips)
    seg = list(strips[0])
    assert len(seg) == 1 and seg[0].text == "▀▀▀"  # equal cells merged into one run
    assert seg[0].style.color.triplet == (255, 0, 0) and seg[0].style.bgcolor.triplet == (0, 255, 0)
    line1 = list(strips[1])
    assert line1[0].style.color.triplet == (0, 0, 255) and line1[0].text == "▀"
    odd = image_to_strips(np.zeros((3, 2, 3), dtype=np.uint8))
    assert len(odd) == 2


def test_frame_renderer_keeps_the_newest_and_paces():
    drawn = []

    class Fake:
        def render(self, obs, w, h):
            return np.full((h, w, 3), obs["v"], dtype=np.uint8)

        def close(self):
            pass

    r = FrameRenderer(Fake, lambda obs, strips: drawn.append((obs["v"], len(strips))), max_hz=20)
    r.set_size(8, 3)
    r.start()
    for v in range(50):
        r.submit({"v": v})
    deadline = time.monotonic() + 3
    while (not drawn or drawn[-1][0] != 49) and time.monotonic() < deadline:
        time.sleep(0.02)
    r.stop()
    assert drawn[-1] == (49, 3)
    assert len(drawn) < 10  # coalesced, not 50 renders


def test_renderer_that_cannot_start_still_delivers_positions():
    got = []

    def broken():
        raise RuntimeError("no pybullet")

    r = FrameRenderer(broken, lambda obs, strips: got.append(strips))
    r.start()
    r.submit({"objects": {}})
    deadline = time.monotonic() + 2
    while not got and time.monotonic() < deadline:
        time.sleep(0.02)
    r.stop()
    assert got == [None] and "no pybullet" in r.error


def test_errors_are_described_with_their_fix(tmp_path):
    from rvlab.agents.llm.base import LLMError
    from rvlab.library.errors import LibraryLocked

    p = describe(LLMError("cannot reach Ollama at http://x:1", "start it: `ollama serve`"))
    assert p.kind == "llm" and "ollama serve" in p.fix and "(fix:" not in p.message
    p = describe(LLMError("model 'm' is not available on Ollama at h", "`ollama pull m`"))
    assert p.title == "Model missing"
    p = describe(LibraryLocked("the library index is in use by another process"))
    assert p.title == "Skill library locked" and "--library" in p.fix
    log = tmp_path / "lab.log"
    try:
        1 / 0
    except ZeroDivisionError as exc:
        p = describe(exc, log)
    assert p.title == "Unexpected error" and str(log) in p.fix and "Traceback" in log.read_text()
    assert "ZeroDivisionError" in p.message
    assert sandbox_problem({"ended": "returned"}) is None
    sp = sandbox_problem({"ended": "step_budget", "error": {"message": "too many steps"}})
    assert "step_budget" in sp.fix and sp.message == "too many steps"


def test_settings_file_merges_and_round_trips(tmp_path):
    path = tmp_path / "rvlab.toml"
    path.write_text('[llm]\nmodel = "old"\nollama_host = "http://h:1"\n[sim]\nscene = "six_cubes"\n')
    save(path, {"llm.model": "qwen2.5-coder:7b", "llm.roles.planner.temperature": 0.3, "sim.realtime": 0.0,
                "loop.verdict_policy": "both_agree"})
    data = tomllib.loads(path.read_text())
    assert data["llm"]["model"] == "qwen2.5-coder:7b" and data["llm"]["ollama_host"] == "http://h:1"
    assert data["llm"]["roles"]["planner"]["temperature"] == 0.3 and data["sim"]["scene"] == "six_cubes"
    assert data["loop"]["verdict_policy"] == "both_agree"
    assert tomllib.loads(dumps(merge({}, {"a.b": 'quote " and \\ slash'})))["a"]["b"] == 'quote " and \\ slash'
    from rvlab.config import load_settings

    s = load_settings(environ={}, path=path)
    assert s.llm.model == "qwen2.5-coder:7b" and s.sim.realtime == 0.0


@pytest.mark.parametrize("module", ["rvlab.tui.bridge", "rvlab.tui.history", "rvlab.tui.errors",
                                    "rvlab.tui.settings_file", "rvlab.tui.edits", "rvlab.tui.timings",
                                    "rvlab.tui.threads", "rvlab.tui.table_view", "rvlab.progress"])
def test_plain_modules_do_not_need_textual(module):
    import subprocess
    import sys

    code = (f"import sys, importlib; importlib.import_module({module!r}); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'textual'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
