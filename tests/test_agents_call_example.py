"""The planner's example cut to its calls (issue 30: replies of at most 120 tokens where the sub-goals name the
calls): on every example and on generated goals, the cut example keeps run()'s keywords and calls, drops what
rvlab does itself (SKILL_METADATA, the result check), and is shown only where the sub-goals name every call;
anywhere else the prompt is the matched one, byte for byte. A reply in the cut form is a valid skill."""

from __future__ import annotations

import ast
import random

import pytest
from hypothesis import given, settings, strategies as st

from rvlab.agents import planner as pl
from rvlab.agents import prompts
from rvlab.agents.call_example import calls_only, names_every_call
from rvlab.agents.curriculum import TaskProposal
from rvlab.agents.decompose import decompose
import rvlab.goals  # noqa: F401  registers every predicate
from rvlab.goals.generate import draw_fixture_goal, draw_goal
from test_agents_support import SEED_SKILL, FakeLLM, scene, scripted_settings


def _skill_calls(source: str) -> list[str]:
    tree = ast.parse(source)
    return [n.args[0].value for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
            and n.func.attr == "call" and isinstance(n.func.value, ast.Name) and n.func.value.id == "skills"
            and n.args and isinstance(n.args[0], ast.Constant)]


@pytest.mark.parametrize("name", pl.EXAMPLES)
def test_every_example_that_calls_a_skill_is_cut_to_its_calls(name):
    full = prompts.load_example(name)
    cut = calls_only(full)
    if not _skill_calls(full):
        assert cut is None  # a robot motion written out is no cut example
        return
    assert cut is not None
    tree = ast.parse(cut)
    assert not any(isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "SKILL_METADATA" for t in n.targets)
                   for n in tree.body)
    assert pl.example_keywords(name) == pl._run_keywords(cut)  # run()'s keywords as the full example's
    assert _skill_calls(cut) == _skill_calls(full)
    run = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "run")
    last = run.body[-1]
    assert isinstance(last, ast.Return) and isinstance(last.value, ast.Constant) and last.value.value is True
    assert len(cut.splitlines()) < len(full.splitlines())
    assert ("import math" in cut) == any(isinstance(n, ast.Name) and n.id == "math" for n in ast.walk(run))


def test_a_cut_keeps_a_return_that_ends_on_a_call_and_other_helpers():
    source = ('import math\n\nSKILL_METADATA = {"name": "x"}\n\nLIMIT = 3\n\n'
              'def run(robot, cube_name="cube_red"):\n    return skills.call("pick_and_place_cube", cube_name=cube_name)\n')
    assert calls_only(source) == ('LIMIT = 3\n\ndef run(robot, cube_name="cube_red"):\n'
                                  '    return skills.call("pick_and_place_cube", cube_name=cube_name)\n')
    assert calls_only("def run(:\n") is None and calls_only("x = 1\n") is None


def _section(prompt: str, heading: str) -> str:
    return prompts.sections(prompt).get(heading, "")


def _draw(seed: int):
    rng = random.Random(seed)
    drawn = draw_fixture_goal(rng) if seed % 3 == 0 else draw_goal(rng)
    task = TaskProposal.from_dict({"name": "drawn_goal", "description": "A drawn goal.", "checks": drawn.checks})
    return drawn.observation, task, decompose(task.checks, drawn.observation)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 100_000))
def test_generated_goals_get_the_cut_example_exactly_where_the_sub_goals_name_every_call(seed):
    obs, task, d = _draw(seed)
    matched = pl.build_prompt(task, obs, [SEED_SKILL], example_mode="matched", decomposition=d)
    calls = pl.build_prompt(task, obs, [SEED_SKILL], example_mode="calls", decomposition=d)
    module, short = pl.reply_form("module"), pl.reply_form("calls")
    assert module["answer"] in matched and short["answer"] not in matched
    full_example, _ = pl.planner_example(task, "matched", d, [SEED_SKILL])
    cut = calls_only(full_example)
    if not (names_every_call(d) and cut):
        assert calls == matched  # nothing changes where the model's code must do more than the calls
        return
    assert short["answer"] in calls and short["check_rule"] in calls and module["check_rule"] not in calls
    example = _section(calls, "good example")
    assert "SKILL_METADATA" not in example and cut.strip() in example
    assert pl._run_keywords(cut) == pl._run_keywords(full_example)  # the parameters line is as agreeable as before
    # everything but the example, the two reply lines and a relative step's line is the matched prompt's
    strip = lambda text, form, ex: text.replace(ex.strip(), "").replace(form["answer"], "").replace(  # noqa: E731
        form["check_rule"], "")
    keywords = pl._run_keywords(cut)
    steps_calls = d.prompt_text(relative_read=True, only=keywords)
    assert steps_calls in calls
    asked = [line for line in steps_calls.splitlines() if line.startswith("run() keyword parameters")]
    names = d.parameter_names()
    if asked and set(keywords) & set(names):  # the line asks only for what the example's run() takes
        assert all(f" {k}=" not in " " + asked[0].split(": ", 1)[1] for k in names if k not in keywords)
    if d._relative():  # one object set on another: the target is read at run time, never written out
        written = [line for line in steps_calls.splitlines() if line.strip().startswith("skills.call(")]
        assert not written and "robot.get_object_position(bottom_cube)" in steps_calls
    else:
        assert all(line in calls for line in d.prompt_text().splitlines() if not line.startswith("run() keyword"))
    calls = calls.replace(steps_calls, d.prompt_text())
    assert strip(calls, short, cut) == strip(matched, module, full_example)


def test_the_drawn_goals_hold_every_kind_so_the_property_above_tests_each():
    kinds = {"cut": 0, "whole": 0, "relative": 0}
    for seed in range(120):
        obs, task, d = _draw(seed)
        full, _ = pl.planner_example(task, "matched", d, [SEED_SKILL])
        cut = names_every_call(d) and calls_only(full)
        kinds["cut" if cut else "whole"] += 1
        kinds["relative"] += bool(cut and d._relative())
    assert kinds["cut"] >= 10 and kinds["whole"] >= 5 and kinds["relative"] >= 1, kinds


def test_a_stack_among_other_steps_keeps_every_step_call():
    """Only a task that is one placement onto one other object reads its target at run time; where such a
    placement is one step of several (run() takes names and targets), every step keeps its call."""
    seen = 0
    for seed in range(200):
        obs, task, d = _draw(seed)
        if len(d.subgoals) < 2 or d.subgoals[0].action != "stack_on" or not names_every_call(d):
            continue
        prompt = pl.build_prompt(task, obs, [SEED_SKILL], example_mode="calls", decomposition=d)
        assert d.prompt_text() in prompt and "read when the skill runs" not in prompt
        seen += 1
    assert seen >= 5


def test_a_reply_in_the_cut_form_is_a_valid_skill_named_by_rvlab():
    obs = scene()
    task = TaskProposal.from_dict({"name": "place_it", "description": "Put cube_red on the table at [0.5, 0.1].",
                                   "checks": [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01},
                                              {"check": "on_table", "obj": "cube_red", "tol": 0.01}]})
    d = decompose(task.checks, obs)
    assert names_every_call(d)
    reply = ('```python\ndef run(robot, cube_name="cube_red", target_xy=[0.5, 0.1], target_z=0.025):\n'
             '    if not skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=target_xy, '
             'target_z=target_z):\n        return False\n    return True\n```')
    llm = FakeLLM({"planner": [reply]})
    settings_ = scripted_settings()
    assert settings_.loop.planner_example == "calls"  # the default
    result = pl.Planner(llm, settings_).plan(task, obs, [SEED_SKILL], known_skills=["pick_and_place_cube"],
                                             decomposition=d)
    assert result.skill.ok, result.skill.problems
    assert result.skill.name and result.skill.description  # derived: the reply wrote no SKILL_METADATA
    prompt = llm.prompts[0][1]
    assert pl.reply_form("calls")["answer"] in prompt and "SKILL_METADATA" not in _section(prompt, "good example")
