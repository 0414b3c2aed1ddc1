"""The real loop never throws a person's edit away: an edit that fails validation goes back to the policy
with its problems (same attempt, no planner call), and runs once it is fixed (scripted stand-in, real
sandbox, physics and library)."""

from __future__ import annotations

import json

from rvlab import events as ev
from rvlab.approval import AutoApproval, CodeDecision
from test_loop import Collector, _run, _settings


class Fixer(AutoApproval):
    """Indents a line wrongly, then (shown the problem) fixes it, as a person at the lab would."""

    def __init__(self) -> None:
        self.asked: list[tuple[int, str, list[str]]] = []

    def review_code(self, task_id, attempt, code, problems):
        self.asked.append((attempt, code, list(problems)))
        if len(self.asked) == 1:
            self.generated = code
            lines = code.splitlines()
            body = next(i for i, line in enumerate(lines) if line.startswith("def run(")) + 1
            self.broken = "\n".join(lines[:body] + ["      robot.log('mis-indented')"] + lines[body:]) + "\n"
            return CodeDecision("approve", code=self.broken)
        if len(self.asked) == 2:
            return CodeDecision("approve", code=code.replace("      robot.log('mis-indented')",
                                                             "    robot.log('fixed by a person')"))
        return CodeDecision("approve")


def test_a_refused_edit_is_asked_again_with_its_problem_and_the_fix_runs(tmp_path):
    events, person = Collector(), Fixer()
    session, summary = _run(_settings(tmp_path, **{"loop.retries": 2}), events, person)
    (a1, _, p1), (a2, code2, p2) = person.asked[:2]
    assert a1 == a2 == 1 and p1 == []  # the same attempt: the planner did not write a new one
    assert code2 == person.broken and p2 and "line" in p2[0] and "indent" in p2[0]
    assert len(person.asked) == 2  # the fix validated and ran
    task = summary["tasks"][0]
    assert task["success"] and task["attempts"] == 1
    assert "fixed by a person" in [e.text for e in events if isinstance(e, ev.LogLine)]
    notices = [e.text for e in events if isinstance(e, ev.Notice)]
    assert any(t.startswith("your edited code was not run") for t in notices)
    said = [e for e in events if p2[0] in getattr(e, "text", "") + " ".join(getattr(e, "problems", []) or [])]
    assert [type(e) for e in said] == [ev.CodeReady]  # the problem is said once, with the code it is in
    planner_calls = [e for e in events if isinstance(e, ev.LLMCalled) and e.role == "planner"]
    assert len(planner_calls) == 1
    attempt = session.recorder.dir / "attempts" / "000-1"
    assert "fixed by a person" in (attempt / "code.py").read_text()
    assert (attempt / "generated.py").read_text() == person.generated
    assert json.loads((attempt / "result.json").read_text())["ok"]


class Stubborn(AutoApproval):
    """A policy that approves the same refused edit again: the attempt is refused, so every policy ends."""

    def review_code(self, task_id, attempt, code, problems):
        return CodeDecision("approve", code="def run(robot):\n  x = (\n")


def test_the_same_refused_edit_approved_again_costs_the_attempt(tmp_path):
    events = Collector()
    _, summary = _run(_settings(tmp_path, **{"loop.retries": 2}), events, Stubborn())
    task = summary["tasks"][0]
    assert not task["success"] and task["attempts"] == 2 and task["ended"] == "invalid_code"
    assert not [e for e in events if isinstance(e, ev.ExecutionStarted)]
