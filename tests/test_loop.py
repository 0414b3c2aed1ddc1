"""The learning loop end to end with the scripted stand-in: real sandbox, real physics, real library."""

import json

import pytest

from rvlab import events as ev
from rvlab.approval import AutoApproval, CodeDecision, StoreDecision, VerdictDecision
from rvlab.agents.naming import set_metadata
from rvlab.loop import build_session
from loop_support import Collector, loop_settings


def _settings(tmp_path, **overrides):
    """`loop_settings` with two tasks for a run that is not given a count."""
    return loop_settings(tmp_path, **{"loop.tasks": 2, **overrides})


def _run(settings, events, policy, tasks=1):
    """One session run to the end and closed; returns the session (its records stay readable) and summary."""
    session = build_session(settings, events, policy)
    try:
        summary = session.loop.run(tasks)
    finally:
        session.close()
    return session, summary


def test_two_tasks_succeed_and_are_stored(tmp_path):
    events = Collector()
    session = build_session(_settings(tmp_path), events, AutoApproval())
    try:
        summary = session.loop.run(2)
        assert summary["backend"] == "scripted"
        assert [t["success"] for t in summary["tasks"]] == [True, True]
        kinds = events.kinds()
        for kind in ("run_started", "proposal_ready", "code_ready", "execution_started", "execution_finished",
                     "verdict_ready", "skill_stored", "task_finished", "run_finished"):
            assert kind in kinds
        assert kinds.index("proposal_ready") < kinds.index("code_ready") < kinds.index("execution_finished") \
            < kinds.index("verdict_ready") < kinds.index("skill_stored")
        stored = [e for e in events if isinstance(e, ev.SkillStored)]
        record = session.library.get(stored[0].name)
        assert record.provenance.source == "learned" and record.provenance.backend == "scripted"
        verdict = next(e for e in events if isinstance(e, ev.VerdictReady)).verdict
        assert verdict["checks"] and all(c["passed"] for c in verdict["checks"])
        run_dir = session.recorder.dir
    finally:
        session.close()
    lines = (run_dir / "events.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["kind"] == "run_started" and json.loads(lines[-1])["kind"] == "run_finished"
    assert (run_dir / "llm.jsonl").read_text().count("\n") == summary["llm_calls"]
    assert json.loads((run_dir / "summary.json").read_text())["tokens_total"] == summary["tokens_total"]
    assert list((run_dir / "attempts").glob("000-1/code.py"))


def test_bug_first_fault_is_retried_with_feedback(tmp_path):
    events = Collector()
    session, summary = _run(_settings(tmp_path, **{"llm.scripted_faults": "bug_first"}), events, AutoApproval())
    task = summary["tasks"][0]
    assert task["success"] and task["attempts"] == 2 and not task["first_attempt_success"]
    first_code = next(e for e in events if isinstance(e, ev.CodeReady))
    # the injected bug (an unknown object name) is caught before it runs, and fed back
    assert first_code.problems
    prompts = [json.loads(l) for l in (session.recorder.dir / "llm.jsonl").read_text().splitlines()]
    planner_prompts = [p["prompt"] for p in prompts if p["role"] == "planner"]
    assert len(planner_prompts) == 2 and "Attempt 1 failed" in planner_prompts[1]
    assert first_code.problems[0][:40] in planner_prompts[1]


LAZY = """SKILL_METADATA = {"name": "lazy_skill", "description": "Claims success without moving.", "tags": []}


def run(robot, **kwargs):
    robot.log("doing nothing")
    return True
"""


class Editor(AutoApproval):
    """A person replaces the first attempt's code with a skill that lies about success."""

    def review_code(self, task_id, attempt, code, problems):
        return CodeDecision("approve", code=LAZY if attempt == 1 else None)


def test_wrong_verdict_fault_is_vetoed_by_checks_and_edited_code_runs(tmp_path):
    events = Collector()
    _, summary = _run(_settings(tmp_path, **{"llm.scripted_faults": "wrong_verdict", "loop.critic": "always"}), events,
                      Editor())  # always: the critic is asked where the checks decide, so the two can disagree
    first = next(e for e in events if isinstance(e, ev.VerdictReady)).verdict
    assert "doing nothing" in [e.text for e in events if isinstance(e, ev.LogLine)]
    assert first["critic_success"] is True and first["checks_passed"] is False
    assert first["success"] is False and first["agreement"] is False
    assert summary["disagreements"] >= 1
    assert "reflection_ready" in events.kinds()
    assert summary["tasks"][0]["success"] and summary["tasks"][0]["attempts"] == 2


class Person(AutoApproval):
    """Edits the code to return False, then overrides the verdict, then renames the skill."""

    def review_code(self, task_id, attempt, code, problems):
        return CodeDecision("approve", code=code)

    def review_verdict(self, task_id, attempt, verdict):
        return VerdictDecision("reject")

    def review_store(self, task_id, name, description):
        return StoreDecision("store", name="renamed_skill", description="A renamed skill.")


def test_reject_fails_the_task_and_nothing_is_stored(tmp_path):
    session = build_session(_settings(tmp_path, **{"loop.retries": 1}), Collector(), Person())
    try:
        summary = session.loop.run(1)
        assert summary["tasks"][0]["success"] is False
        assert "renamed_skill" not in session.library.names()
    finally:
        session.close()


def test_set_metadata_rewrites_only_the_literal():
    src = 'import math\nSKILL_METADATA = {\n  "name": "a", "description": "d", "tags": []}\n\ndef run(robot):\n    return True\n'
    out = set_metadata(src, name="b", description="new")
    assert "'name': 'b'" in out and "'description': 'new'" in out and out.endswith("return True\n")
    assert out.startswith("import math\n")


def test_miss_first_fault_runs_reflection_and_retry(tmp_path):
    events = Collector()
    session, summary = _run(_settings(tmp_path, **{"llm.scripted_faults": "miss_first"}), events, AutoApproval())
    task = summary["tasks"][0]
    assert task["success"] and task["attempts"] == 2
    reflection = next(e for e in events if isinstance(e, ev.ReflectionReady)).reflection
    assert reflection["root_cause"] or reflection["analysis"]
    prompts = [json.loads(l) for l in (session.recorder.dir / "llm.jsonl").read_text().splitlines()]
    second = [p["prompt"] for p in prompts if p["role"] == "planner"][1]
    assert "Failed checks" in second and "near_xy" in second  # the numbers of the failed check are fed back


def test_ladder_curriculum_needs_no_llm_call_for_proposals(tmp_path):
    events = Collector()
    session, summary = _run(_settings(tmp_path, **{"loop.curriculum": "ladder"}), events, AutoApproval(), 2)
    roles = [e.role for e in events if isinstance(e, ev.LLMCalled)]
    assert "curriculum" not in roles and roles.count("planner") == 2
    proposals = [e.proposal for e in events if isinstance(e, ev.ProposalReady)]
    assert [p["name"] for p in proposals] == ["place_cube_at_spot", "put_cube_in_box"]
    assert all(p["source"] == "ladder" for p in proposals)
    assert [t["success"] for t in summary["tasks"]] == [True, True]


class ReturnsFalseFirst(AutoApproval):
    """A person wraps the first attempt's (correct) code so that run() returns False after the moves."""

    def review_code(self, task_id, attempt, code, problems):
        if attempt > 1:
            return CodeDecision("approve", code=None)
        wrapped = (code + "\n\nfirst_run = run\n\n\n"
                   "def run(robot, **kwargs):\n    first_run(robot, **kwargs)\n    return False\n")
        return CodeDecision("approve", code=wrapped)


@pytest.mark.parametrize("mode, reflections", [("always", 1), ("when_checks_fail", 0)])
def test_reflection_setting_skips_the_call_when_every_check_passed(tmp_path, mode, reflections):
    events = Collector()
    settings = _settings(tmp_path, **{"loop.curriculum": "ladder", "loop.reflection": mode})
    session, summary = _run(settings, events, ReturnsFalseFirst())
    first = next(e for e in events if isinstance(e, ev.VerdictReady)).verdict
    assert first["checks_passed"] is True and first["success"] is False
    roles = [e.role for e in events if isinstance(e, ev.LLMCalled)]
    assert roles.count("reflection") == reflections
    prompts = [json.loads(l) for l in (session.recorder.dir / "llm.jsonl").read_text().splitlines()]
    second = [p["prompt"] for p in prompts if p["role"] == "planner"][1]
    assert "Keep the moves exactly as they were" in second
    assert summary["tasks"][0]["success"] and summary["tasks"][0]["attempts"] == 2


class AsksTheCritic(AutoApproval):
    """Asks for the critic's opinion on each verdict that has none (twice: the second ask asks nothing more)."""

    def __init__(self):
        self.verdicts: list[dict] = []

    def review_verdict(self, task_id, attempt, verdict):
        self.verdicts.append(verdict)
        if len(self.verdicts) <= 2:
            return VerdictDecision("ask_critic")
        return VerdictDecision("accept")


def test_a_person_can_ask_the_critic_about_a_checked_attempt_it_was_not_asked_about(tmp_path):
    person, events = AsksTheCritic(), Collector()
    _, summary = _run(_settings(tmp_path), events, person)
    first, second, third = person.verdicts
    assert first["critic"] is None and first["checks_passed"] is True  # by default the checks decide alone
    assert second["critic"] is not None and second["critic_success"] is not None  # asked once, on request
    assert third == second  # asking again repeats nothing
    roles = [e.role for e in events if isinstance(e, ev.LLMCalled)]
    task = summary["tasks"][0]
    assert task["success"] and task["critic_success"] == second["critic_success"]
    assert [e.verdict for e in events if isinstance(e, ev.VerdictReady)] == [first, second]
    assert roles.count("critic") == 1
