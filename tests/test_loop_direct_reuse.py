"""Direct reuse end to end (issue 30): a task whose sub-goal a verified learned skill covers is tried with that call
as its code and no planner request; when that attempt fails, its failed checks are the feedback of a planned
attempt within the same task. The real Ollama client against the fake Ollama server, the real library (learned
by the first task of the same run), sandbox and physics."""

from __future__ import annotations

import json
from pathlib import Path

from fake_ollama import FakeOllama, Reply
from loop_support import Collector, loop_settings

from rvlab import events as ev
from rvlab.approval import AutoApproval
from rvlab.loop import build_session

LEARN_XY = [0.4, 0.15]  # where the first task puts cube_red: the learned skill's default target
REUSE_XY = [0.38, -0.27]  # where the second puts cube_green: a free table spot on the other side


def place_skill(target_y: str) -> str:
    """A planner reply: a place skill whose y target is `target_y` (an expression of `target_xy`)."""
    return f'''```python
SKILL_METADATA = {{"name": "place_cube_at", "description": "Set a cube down on the table at a target x, y.", "tags": ["place"]}}

def run(robot, cube_name="cube_red", target_xy={LEARN_XY}):
    return bool(skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=[target_xy[0], {target_y}]))
```'''


def task_file(path: Path) -> Path:
    path.write_text(f'''[[tasks]]
name = "red_to_spot"
description = "Put cube_red at {LEARN_XY}."
checks = [{{check = "near_xy", obj = "cube_red", xy = {LEARN_XY}}}]

[[tasks]]
name = "green_to_spot"
description = "Put cube_green at {REUSE_XY}."
checks = [{{check = "near_xy", obj = "cube_green", xy = {REUSE_XY}}}]
''')
    return path


def run_two_tasks(tmp_path: Path, *replies: Reply, reuse: str = "direct") -> tuple[dict, Collector, list[dict]]:
    """Both tasks in one session against the fake server; (summary, events, the planner requests' bodies)."""
    events = Collector()
    with FakeOllama() as fake:
        fake.queue(*replies)
        settings = loop_settings(tmp_path, **{"llm.backend": "ollama", "llm.ollama_host": fake.url,
                                              "loop.task_file": str(task_file(tmp_path / "tasks.toml")),
                                              "loop.reuse": reuse, "loop.tasks": 2})
        session = build_session(settings, events, AutoApproval())
        try:
            summary = session.loop.run(2)
        finally:
            session.close()
        assert fake.errors == []
        bodies = [r.body for r in fake.chat_requests()]
    planner = [b for b in bodies if "You write one Python skill" in json.dumps(b["messages"])]
    assert len(planner) == len(bodies)  # given tasks with checks: no other role is asked
    return summary, events, planner


def stored_refs(events: Collector) -> list[str]:
    return [f"{e.name}@{e.version}" for e in events if isinstance(e, ev.SkillStored)]


def test_a_covered_task_runs_the_learned_skill_with_no_planner_request(tmp_path):
    summary, events, planner = run_two_tasks(tmp_path, Reply(text=place_skill("target_xy[1]")))
    learned, reused = summary["tasks"]
    assert learned["success"] and not learned["reused"]
    [ref] = stored_refs(events)  # only the first task stored a skill; the second is that skill again
    assert len(planner) == 1 and "cube_red" in json.dumps(planner[0]["messages"])  # the first task's only
    assert reused["success"] and reused["attempts"] == 1 and reused["llm_calls"] == 0
    assert (reused["reused"], reused["reuse_verified"], reused["skill"], reused["same_as"]) == (ref, True, ref, ref)
    code = [e for e in events if isinstance(e, ev.CodeReady) and e.task_id == 1]
    assert [e.reused for e in code] == [ref]
    assert f'skills.call("{ref.split("@")[0]}"' in code[0].code and "cube_green" in code[0].code
    verdict = [e.verdict for e in events if isinstance(e, ev.VerdictReady) and e.task_id == 1]
    assert [v["reused"] for v in verdict] == [ref] and verdict[0]["checks_passed"]


def test_a_failed_direct_attempt_falls_back_to_a_planned_one_in_the_same_task(tmp_path):
    # learned on a spot with y > 0, the skill mirrors every y onto that side: verified there, wrong here
    summary, events, planner = run_two_tasks(tmp_path, Reply(text=place_skill("abs(target_xy[1])")),
                                             Reply(text=place_skill("target_xy[1]")))
    learned, fixed = stored_refs(events)  # the fallback's planned skill behaves otherwise: stored as a new version
    task = summary["tasks"][1]
    assert task["success"] and task["attempts"] == 2 and not task["first_attempt_success"]
    assert (task["reused"], task["reuse_verified"], task["skill"], task["llm_calls"]) == (learned, False, fixed, 1)
    assert len(planner) == 2  # the first task's, then the fallback's: none for the direct attempt itself
    fallback_prompt = planner[1]["messages"][-1]["content"]
    assert "Attempt 1 failed" in fallback_prompt and "cube_green" in fallback_prompt
    first = next(e.verdict for e in events if isinstance(e, ev.VerdictReady) and e.task_id == 1)
    assert first["reused"] == task["reused"] and not first["checks_passed"]
    assert not [e for e in events if isinstance(e, ev.ReflectionReady)]  # facts fed back, no model call
    kinds = [(e.kind, e.attempt) for e in events if e.task_id == 1 and e.kind in ("code_ready", "verdict_ready")]
    assert kinds == [("code_ready", 1), ("verdict_ready", 1), ("code_ready", 2), ("verdict_ready", 2)]


def test_with_reuse_plan_every_attempt_is_planned(tmp_path):
    summary, events, planner = run_two_tasks(tmp_path, Reply(text=place_skill("target_xy[1]")),
                                             Reply(text=place_skill("target_xy[1]")), reuse="plan")
    assert len(planner) == 2 and not any(t["reused"] for t in summary["tasks"])
    assert not any(e.reused for e in events if isinstance(e, ev.CodeReady))
