"""The scripted backend through the real agents: all nine ladder tasks proposed, planned, validated, run on a
kinematic fake robot, judged; faults; determinism; honest accounting."""

from __future__ import annotations

import json

import pytest

from rvlab.agents import critic as cr
from rvlab.agents import curriculum as cur
from rvlab.agents import planner as pl
from rvlab.agents import prompts
from rvlab.agents import reflection as rf
from rvlab.agents.ladder import LADDER
from rvlab.agents.llm.base import LLMError, Message
from rvlab.agents.llm.scripted import ScriptedBackend
from rvlab.goals import vocabulary as ck
from test_agents_support import (SEED_SKILL, SIX_CUBES, FakeRobot, FakeSkills, moved, run_skill, scene, schema_errors,
                                 scripted_settings)

LADDER_NAMES = [name for name, _ in LADDER]


def run_ladder(obs, tasks=9, faults=""):
    """The learning loop in miniature (scene reset per task), returning what happened per task."""
    settings = scripted_settings(faults)
    llm = ScriptedBackend(settings)
    curriculum, planner = cur.Curriculum(llm, settings), pl.Planner(llm, settings)
    critic, reflector = cr.Critic(llm, settings), rf.Reflector(llm, settings)
    library = [prompts.SkillInfo.from_any(SEED_SKILL)]
    sources: dict[str, str] = {}
    completed: list[str] = []
    log = []
    for _ in range(tasks):
        proposed = curriculum.propose(obs, library, completed, [])
        assert proposed.ok, proposed.problems
        task = proposed.proposal
        assert schema_errors(json.loads(proposed.calls[-1].response.text), cur.PROPOSAL_SCHEMA) == []
        feedback: list[str] = []
        for attempt in range(1, 4):
            plan = planner.plan(task, obs, library, feedback, known_skills=[s.name for s in library])
            if not plan.skill.ok:
                refl = reflector.reflect(task, plan.skill.code, None, (), plan.skill.problems)
                feedback.append(rf.format_feedback(attempt, problems=plan.skill.problems, reflection=refl.reflection))
                continue
            robot = FakeRobot(obs)
            skills = FakeSkills(robot, sources)
            returned = run_skill(plan.skill.code, robot, skills)
            post = robot.get_observation()
            results = ck.evaluate_all(task.checks, obs, post)
            result = {"ok": bool(returned), "returned": returned, "error": None, "logs": robot.logs, "pre": obs,
                      "post": post, "ended": "returned", "sim_time_s": 1.0}
            judged = critic.judge(task, code=plan.skill.code, result=result)
            verdict = cr.decide(results, judged.verdict, settings.loop.verdict_policy)
            log.append({"task": task, "attempt": attempt, "skill": plan.skill, "returned": returned,
                        "results": results, "critic": judged.verdict, "verdict": verdict, "called": skills.called})
            if verdict.success:
                completed.append(task.name)
                if plan.skill.name not in sources:
                    sources[plan.skill.name] = plan.skill.code
                    library.append(prompts.SkillInfo(plan.skill.name, plan.skill.description, plan.skill.params))
                break
    return log, completed


def test_all_nine_ladder_tasks_on_the_default_scene():
    log, completed = run_ladder(scene())
    assert completed == LADDER_NAMES
    for entry in log:
        assert entry["returned"] is True, entry["task"].name
        assert all(r.passed for r in entry["results"]), [r.detail for r in entry["results"] if not r.passed]
        assert entry["critic"].success and entry["verdict"].agreement is True
    by_task = {e["task"].name: e for e in log}
    assert [e["task"].difficulty for e in log] == sorted(e["task"].difficulty for e in log)
    skill_names = [by_task[n]["skill"].name for n in LADDER_NAMES]
    assert skill_names == ["place_cube_at", "put_cube_in_box", "stack_cubes", "arrange_cubes_in_line", "build_pyramid",
                           "sort_cubes_by_colour", "build_l_shape", "build_square", "build_staircase"]
    # later skills compose the ones learned earlier in the run
    assert 'skills.call("arrange_cubes_in_line"' in by_task["pyramid_of_three_cubes"]["skill"].code
    assert 'skills.call("stack_cubes"' in by_task["staircase_of_cubes"]["skill"].code
    assert "stack_cubes" in by_task["staircase_of_cubes"]["called"]
    assert 'skills.call("arrange_cubes_in_line"' in by_task["sort_cubes_by_colour"]["skill"].code
    sort_checks = by_task["sort_cubes_by_colour"]["task"].checks
    order = next(c for c in sort_checks if c["check"] == "order")["objs"]
    assert order == ["cube_red", "cube_yellow", "cube_green", "cube_blue"]


def test_past_the_ladder_the_stand_in_proposes_nothing_and_no_rung_repeats():
    """The scripted stand-in invents no task: past the ladder its answer is refused (no name, difficulty 0), so
    the curriculum reports that it has no valid new task instead of starting the ladder over."""
    settings = scripted_settings("")
    curriculum = cur.Curriculum(ScriptedBackend(settings), settings)
    obs = scene(SIX_CUBES, box=None)
    proposed = curriculum.propose(obs, [prompts.SkillInfo.from_any(SEED_SKILL)],
                                  [n for n in LADDER_NAMES if n != "put_cube_in_box"], [], fallback=False)
    assert not proposed.ok and proposed.proposal is None and not proposed.fallback
    assert any("'name' must be" in p for p in proposed.problems)
    assert len(proposed.calls) == cur.MAX_ASKS


def test_six_cube_scene_without_box():
    log, completed = run_ladder(scene(SIX_CUBES, box=None), tasks=8)
    assert "put_cube_in_box" not in completed
    assert completed == [n for n in LADDER_NAMES if n != "put_cube_in_box"]
    stair = next(e for e in log if e["task"].name == "staircase_of_cubes")
    stacks = [c["objs"] for c in stair["task"].checks if c["check"] == "stack"]
    assert [len(s) for s in stacks] == [2, 3]  # columns 1, 2, 3 with six cubes
    assert len(next(c for c in next(e for e in log if e["task"].name == "sort_cubes_by_colour")["task"].checks
                    if c["check"] == "order")["objs"]) >= 4


def test_bug_first_is_caught_fed_back_and_fixed():
    log, completed = run_ladder(scene(), tasks=3, faults="bug_first")
    assert completed == LADDER_NAMES[:3]
    assert all(e["attempt"] == 2 for e in log)  # every first attempt was rejected statically, the second ran


def test_bug_first_feedback_reaches_the_planner():
    settings = scripted_settings("bug_first")
    llm = ScriptedBackend(settings)
    obs = scene()
    task = cur.Curriculum(llm, settings).propose(obs, [SEED_SKILL]).proposal
    first = pl.Planner(llm, settings).plan(task, obs, [SEED_SKILL])
    assert any("unknown object 'cube_rde'" in p for p in first.skill.problems)
    refl = rf.Reflector(llm, settings).reflect(task, first.skill.code, None, (), first.skill.problems)
    assert refl.reflection.parsed and "cube_rde" in refl.reflection.root_cause
    assert any("cube_red" in f for f in refl.reflection.suggested_fixes)
    fb = rf.format_feedback(1, problems=first.skill.problems, reflection=refl.reflection)
    second = pl.Planner(llm, settings).plan(task, obs, [SEED_SKILL], [fb])
    assert second.skill.ok and "cube_rde" not in second.skill.code
    assert "cube_rde" in second.call.prompt  # the feedback was in the prompt


def test_critic_is_honest_and_wrong_verdict_fault_disagrees():
    obs = scene()
    task = cur.TaskProposal("stack_two_cubes", "Stack cube_red on cube_green.", "", [
        {"check": "on_top", "a": "cube_red", "b": "cube_green", "tol": 0.01}], 3)
    missed = moved(obs, cube_red=[0.59, -0.1, 0.025])
    result = {"returned": True, "error": None, "ended": "returned", "logs": [], "pre": obs, "post": missed}
    honest = cr.Critic(ScriptedBackend(scripted_settings()), scripted_settings()).judge(task, result=result)
    assert honest.verdict.parsed and not honest.verdict.success
    assert "z gap 0.0000" in honest.verdict.reasoning  # cites the numbers
    lying = cr.Critic(ScriptedBackend(scripted_settings("wrong_verdict")), scripted_settings()).judge(task, result=result)
    assert lying.verdict.success
    verdict = cr.decide(ck.evaluate_all(task.checks, obs, missed), lying.verdict, "checks_veto")
    assert not verdict.success and verdict.disagreement
    assert cr.decide(ck.evaluate_all(task.checks, obs, missed), lying.verdict, "critic_only").success


def test_deterministic_and_honest_accounting():
    settings = scripted_settings()
    a, b = ScriptedBackend(settings), ScriptedBackend(settings)
    text = cur.build_prompt(scene(), [SEED_SKILL])
    msgs = prompts.to_messages(text)
    streamed: list[str] = []
    r1 = a.complete("curriculum", msgs, temperature=0.7, max_tokens=600, model="qwen2.5-coder:1.5b",
                    on_token=streamed.append)
    r2 = b.complete("curriculum", msgs, temperature=0.7, max_tokens=600, model="qwen2.5-coder:1.5b")
    assert r1.text == r2.text and "".join(streamed) == r1.text
    assert r1.backend == "scripted" and r1.model == "scripted" and r1.extra["tokens_estimated"] is True
    assert r1.prompt_tokens == prompts.count_tokens("\n\n".join(m.content for m in msgs))
    assert r1.completion_tokens == prompts.count_tokens(r1.text)
    assert "not an LLM" in a.describe()
    assert "bug_first" in ScriptedBackend(scripted_settings("bug_first")).describe()


def test_errors_are_clear():
    with pytest.raises(LLMError, match="unknown fault"):
        ScriptedBackend(scripted_settings("explode"))
    llm = ScriptedBackend(scripted_settings())
    with pytest.raises(LLMError, match="unknown role 'poet'"):
        llm.complete("poet", [Message("user", "hi")], temperature=0, max_tokens=1, model="m")
    with pytest.raises(LLMError, match="custom template must keep its headings"):
        llm.complete("planner", [Message("user", "write code")], temperature=0, max_tokens=1, model="m")


def test_failed_tasks_are_revisited_after_untried_ones():
    settings = scripted_settings()
    c = cur.Curriculum(ScriptedBackend(settings), settings)
    obs = scene()
    nxt = c.propose(obs, [SEED_SKILL], LADDER_NAMES[:2], ["stack_two_cubes"]).proposal
    assert nxt.name == "line_of_three_cubes"
    rest = [n for n in LADDER_NAMES if n != "stack_two_cubes"]
    assert c.propose(obs, [SEED_SKILL], rest, ["stack_two_cubes"]).proposal.name == "stack_two_cubes"


def test_without_the_seed_skill_the_code_uses_raw_moves():
    settings = scripted_settings()
    llm = ScriptedBackend(settings)
    obs = scene()
    task = cur.Curriculum(llm, settings).propose(obs, [], LADDER_NAMES[:2]).proposal
    plan = pl.Planner(llm, settings).plan(task, obs, [], known_skills=[])
    assert plan.skill.ok and "robot.move_ee(" in plan.skill.code and "skills.call" not in plan.skill.code
    robot = FakeRobot(obs)
    assert run_skill(plan.skill.code, robot, FakeSkills(robot)) is True
    assert all(r.passed for r in ck.evaluate_all(task.checks, obs, robot.get_observation()))


def test_typed_request_through_the_scripted_curriculum_and_generic_plan():
    settings = scripted_settings()
    llm = ScriptedBackend(settings)
    obs = scene()
    result = cur.Curriculum(llm, settings).propose(obs, [SEED_SKILL], request="stack cube_blue on top of cube_yellow")
    assert result.ok and result.proposal.checks[0]["check"] == "on_top"
    plan = pl.Planner(llm, settings).plan(result.proposal, obs, [SEED_SKILL])
    assert plan.skill.ok and plan.skill.name == "place_objects_at_targets"
    robot = FakeRobot(obs)
    run_skill(plan.skill.code, robot, FakeSkills(robot))
    assert all(r.passed for r in ck.evaluate_all(result.proposal.checks, obs, robot.get_observation()))


def test_scripted_reflection_after_a_runtime_failure():
    settings = scripted_settings()
    obs = scene()
    task = cur.TaskProposal("stack_two_cubes", "Stack cube_red on cube_green.", "", [
        {"check": "on_top", "a": "cube_red", "b": "cube_green", "tol": 0.01}], 3)
    post = moved(obs, cube_red=[0.55, -0.1, 0.025])
    results = ck.evaluate_all(task.checks, obs, post)
    out = rf.Reflector(ScriptedBackend(settings), settings).reflect(
        task, "...", {"returned": False, "error": None, "ended": "returned", "pre": obs, "post": post}, results)
    assert out.reflection.parsed and "z gap" in out.reflection.analysis and out.reflection.suggested_fixes
    err = rf.Reflector(ScriptedBackend(settings), settings).reflect(
        task, "...", {"returned": None, "ended": "raised", "pre": obs, "post": obs,
                      "error": {"type": "NameError", "message": "name 'x' is not defined", "line": 9}})
    assert "line 9" in err.reflection.root_cause


@pytest.mark.parametrize("faults", ["", "wrong_verdict"])
def test_the_stand_in_critic_never_verifies_a_task_without_checks(faults):
    obs = scene()
    task = cur.TaskProposal("wave_hello", "Wave at the camera.", "", [], 3)
    done = moved(obs, cube_red=[0.59, -0.1, 0.025])  # something moved and run() returned True: still no verdict
    result = {"returned": True, "error": None, "ended": "returned", "logs": [], "pre": obs, "post": done}
    judged = cr.Critic(ScriptedBackend(scripted_settings(faults)), scripted_settings()).judge(task, result=result)
    assert judged.verdict.parsed and not judged.verdict.success
    assert not cr.decide([], judged.verdict, "checks_veto").success
