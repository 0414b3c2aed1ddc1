"""Planner: prompt content, code extraction from messy replies, static validation of the skill contract."""

from __future__ import annotations

import json

import pytest

from rvlab.agents import planner as pl
from rvlab.agents import prompts
from rvlab.agents.curriculum import TaskProposal
from rvlab.goals import vocabulary as ck
from rvlab.goals.goal import known_objects
from test_agents_support import SEED_SKILL, FakeLLM, scene, scripted_settings
from rvlab import config
from rvlab.agents import planner, prompts

OBS = scene()
OBJECTS = known_objects(OBS)

def _task(**fields):
    """A task made where tasks enter (checks typed), from the fields a test names."""
    return TaskProposal.from_dict({"name": "t", "description": "d", **fields})

TASK = TaskProposal("stack_red_on_green", "Put cube_red on cube_green.", "cube_red on cube_green",
                    [{"check": "on_top", "a": "cube_red", "b": "cube_green", "tol": 0.01}], 3, ["pick_and_place_cube"])

GOOD = '''import math

SKILL_METADATA = {"name": "stack_cubes", "description": "Set one cube on top of another.", "tags": ["stack"]}


def run(robot, top_cube="cube_red", bottom_cube="cube_green"):
    bottom = robot.get_object_position(bottom_cube)
    ok = skills.call("pick_and_place_cube", cube_name=top_cube, target_xy=[bottom[0], bottom[1]], target_z=bottom[2] + 0.05)
    top = robot.get_object_position(top_cube)
    return ok and math.hypot(top[0] - bottom[0], top[1] - bottom[1]) < 0.01
'''


def validate(code, **kw):
    kw.setdefault("known_objects", OBJECTS)
    kw.setdefault("skills", [SEED_SKILL])
    return pl.validate_skill(code, **kw)


def test_prompt_has_api_rules_examples_skills_scene_task_and_feedback():
    text = pl.build_prompt(TASK, OBS, [SEED_SKILL], ["### Attempt 1 failed\nError: NameError at line 7: x"])
    for part in ("robot.move_ee(target_xyz, pos_tolerance=0.02, timeout_s=10.0, yaw=None)", "## Good example",
                 "## Bad example", 'pick_and_place_cube(cube_name="cube_red", target_xy=[0.5, 0.0], target_z=None)',
                 "cube_green: [0.550, -0.100, 0.025]", "Task: stack_red_on_green (difficulty 3)",
                 '"check": "on_top"', "## Previous attempts", "NameError at line 7"):
        assert part in text, part
    assert "offset" in text  # written for an accurate robot: offsets are named as a mistake
    no_feedback = pl.build_prompt(TASK, OBS, [SEED_SKILL])
    assert "Previous attempts" not in no_feedback and "\n\n\n" not in no_feedback


def test_good_code_validates_and_reports_params_and_calls():
    skill = validate(GOOD)
    assert skill.problems == []
    assert skill.name == "stack_cubes" and skill.tags == ["stack"]
    assert skill.params == {"top_cube": "cube_red", "bottom_cube": "cube_green"}
    assert skill.calls == ["pick_and_place_cube"]


@pytest.mark.parametrize("reply", [
    "```python\n" + GOOD + "```",
    "Sure, here is the skill.\n\n```python\n" + GOOD + "```\n\nThis picks the cube and stacks it.",
    "```\n" + GOOD + "```",
    "Here:\n" + GOOD + "\nThis should work because the robot is accurate.",
    "```python\n" + GOOD,  # cut off by the token limit before the closing fence
    "First a helper:\n```python\nx = 1\n```\nAnd the skill:\n```python\n" + GOOD + "```\nUsage:\n```python\nrun(robot)\n```",
])
def test_extract_code_from_messy_replies(reply):
    code, problems = pl.extract_code(reply)
    assert problems == []
    assert validate(code).problems == [], code


def test_extract_code_corrected_block_wins_and_split_blocks_join():
    wrong = GOOD.replace("cube_green", "cube_greem")
    code, _ = pl.extract_code(f"```python\n{wrong}```\nOops, fixed:\n```python\n{GOOD}```")
    assert "cube_greem" not in code
    meta, body = GOOD.split("\n\n\ndef run")
    code, _ = pl.extract_code(f"```python\n{meta}\n```\n```python\ndef run{body}```")
    assert validate(code).problems == []


def test_no_code_at_all():
    code, problems = pl.extract_code("I cannot do that.")
    assert code == "" and "no Python code found" in problems[0]


@pytest.mark.parametrize("code, subject", [
    (GOOD.replace('"cube_red"', '"cube_rde"'), "'cube_rde'"),  # a misspelt default, read by get_object_position
    (GOOD.replace('"cube_red"', '"cube_1"'), "'cube_1'"),
    (GOOD.replace("robot.get_object_position(bottom_cube)", 'robot.get_object_position("blue")'), "'blue'"),
    (GOOD.replace('"pick_and_place_cube"', '"pick_place"'), "'pick_place'"),
    (GOOD.replace("cube_name=top_cube", "cube=top_cube"), "'cube'"),
    (GOOD.replace("SKILL_METADATA = ", "META = "), "SKILL_METADATA"),
    (GOOD.replace('"tags": ["stack"]', '"tags": 5'), "'tags'"),
    (GOOD.replace(', "tags": ["stack"]', ""), "'tags'"),
    (GOOD.replace('"name": "stack_cubes", ', ""), "'name'"),
    (GOOD.replace("def run(robot, top_cube=\"cube_red\", bottom_cube=\"cube_green\")",
                  "def run(robot, top_cube=\"cube_red\", *, bottom_cube)"), "'bottom_cube'"),
    (GOOD.replace("def run(robot,", "def run(arm,"), "`robot`"),
    (GOOD.replace("def run(", "def execute("), "def run(robot"),
    (GOOD.replace("    return ok and", "    ok = ok and"), "return"),
    (GOOD.replace("import math", "import os"), "'os'"),
    (GOOD.replace('"stack_cubes"', '"Stack Cubes!"'), "'Stack Cubes!'"),
    (GOOD.replace("    top = ", "    top = = "), "line 9"),
])
def test_each_kind_of_problem_yields_exactly_one_message(code, subject):
    """One pass owns each problem (the sandbox's for the contract, the policy and the names it knows, the
    planner's for what only it knows), so a mistake is said once, naming what to fix."""
    problems = validate(code).problems
    assert len(problems) == 1 and subject in problems[0], problems


def test_two_problems_are_two_messages():
    code = GOOD.replace("SKILL_METADATA = ", "META = ").replace('"cube_red"', '"cube_rde"')
    problems = validate(code).problems
    assert len(problems) == 2 and sum("'cube_rde'" in p for p in problems) == 1, problems


@pytest.mark.parametrize("name", ["stack_cube_red_on_cube_green", "stack_red_on_green", "task_3", "stack_cubes_2",
                                  "pick_and_place_cube"])
def test_a_task_specific_or_clashing_name_does_not_fail_the_attempt(name):
    """Names are the library's business (derived at store time, rvlab.agents.naming): the code runs the same."""
    assert validate(GOOD.replace('"stack_cubes"', f'"{name}"')).problems == []


def test_planner_validation_completes_missing_metadata_instead_of_failing():
    obs = {"objects": {"cube_red": {"position": [0.45, -0.2, 0.025], "size": [0.05] * 3, "color": "red"},
                       "cube_green": {"position": [0.55, -0.1, 0.025], "size": [0.05] * 3, "color": "green"}}}
    task = TaskProposal.from_dict({"name": "stack_it", "description": "Put cube_red on cube_green.", "checks": [], "difficulty": 2})
    for code in (GOOD.replace('"name": "stack_cubes", ', ""), GOOD.replace('"stack_cubes"', '"Stack Cubes!"'),
                 GOOD.replace(', "tags": ["stack"]', "")):
        planned = pl.Planner.validate(code, task, obs, [{"name": "pick_and_place_cube",
                                                         "params": {"cube_name": "c", "target_xy": [0, 0], "target_z": None}}])
        assert planned.problems == [], planned.problems
        assert planned.name and planned.description


def test_strings_in_metadata_and_fstrings_are_not_object_names():
    code = GOOD.replace('"Set one cube on top of another."', '"Set cube_a on cube_b."').replace(
        "    return ok and", '    robot.log(f"cube_rde {ok}")\n    return ok and')
    assert validate(code).problems == []


def test_known_skills_beyond_the_shown_ones():
    code = GOOD.replace('"pick_and_place_cube"', '"stack_cubes_gently"').replace(
        "cube_name=top_cube, target_xy=[bottom[0], bottom[1]], target_z=bottom[2] + 0.05", "top=top_cube")
    assert validate(code, known_skills=["pick_and_place_cube", "stack_cubes_gently"]).problems == []


def test_planner_agent_round_trip_with_a_fake_model():
    llm = FakeLLM({"planner": ["Here you go:\n```python\n" + GOOD + "```"]})
    result = pl.Planner(llm, scripted_settings()).plan(TASK, OBS, [SEED_SKILL], known_skills=["pick_and_place_cube"])
    assert result.skill.ok and result.skill.name == "stack_cubes"
    assert result.call.role == "planner" and result.call.prompt_tokens_estimate > 1000
    role, prompt, schema = llm.prompts[0]
    assert role == "planner" and schema is None and "## Task" in prompt


def test_planner_agent_reports_missing_code_as_a_problem():
    llm = FakeLLM({"planner": ["Sorry, I don't know."]})
    result = pl.Planner(llm, scripted_settings()).plan(TASK, OBS, [SEED_SKILL])
    assert not result.skill.ok and "no Python code found" in result.skill.problems[0]


def test_sandbox_policy_is_used_when_present(monkeypatch):
    import sys
    import types

    from rvlab.sandbox.validation import SourceProblem

    seen = {}

    def source_problems(source, known_objects=None, known_skills=None):
        seen.update(objects=known_objects, skills=known_skills)
        return [SourceProblem("object", "line 6: unknown object 'cube_rde' (policy wording)", "cube_rde"),
                SourceProblem("policy", "line 3: policy says no")]

    module = types.ModuleType("rvlab.sandbox.validation")
    module.source_problems = source_problems
    monkeypatch.setitem(sys.modules, "rvlab.sandbox.validation", module)
    problems = validate(GOOD.replace('"cube_red"', '"cube_rde"'), known_skills=["pick_and_place_cube"]).problems
    assert seen == {"objects": OBJECTS, "skills": ["pick_and_place_cube"]}
    assert problems == ["line 6: unknown object 'cube_rde' (policy wording)", "line 3: policy says no"]


def test_calls_to_library_skills_not_shown_are_checked_for_their_keywords():
    # Seen with the 1.5B model: it called a learned skill it was not shown, with invented keywords.
    code = ('SKILL_METADATA = {"name": "build_staircase", "description": "d", "tags": ["t"]}\n\n'
            'def run(robot):\n    return skills.call("stack_two_cubes", cube_names=["cube_green"], targets=[])\n')
    llm = FakeLLM({"planner": ["```python\n" + code + "```"]})
    learned = prompts.SkillInfo("stack_two_cubes", params={"top_cube": "cube_red", "bottom_cube": "cube_green"})
    result = pl.Planner(llm, scripted_settings()).plan(TASK, scene(), [SEED_SKILL], known_skills=[
        "pick_and_place_cube", "stack_two_cubes"], callable_skills=[learned])
    assert any("stack_two_cubes" in p and "cube_names" in p and "top_cube, bottom_cube" in p
               for p in result.skill.problems), result.skill.problems
    assert "stack_two_cubes" not in llm.prompts[0][1]  # validation knows it; the prompt did not show it


def test_matched_example_follows_how_many_objects_move():
    """Small models copy the example's structure: a placement next to an object that stays (one object moves,
    a spacing check) must not get the several-cubes row to copy; a lift gets the grasp-and-hold example."""
    from rvlab.agents.planner import choose_example
    beside = [{"check": "near_xy", "obj": "cube_red", "xy": [0.37, 0.0]},
              {"check": "spacing", "objs": ["cube_red", "cube_blue"], "d": 0.08, "axis": "x"},
              {"check": "unchanged", "except": ["cube_red"]}]
    pair_row = [{"check": "spacing", "objs": ["cube_red", "cube_blue"], "d": 0.08, "axis": "y"},
                {"check": "near_xy", "obj": "cube_red", "xy": [0.4, 0.1]},
                {"check": "near_xy", "obj": "cube_blue", "xy": [0.4, 0.18]}]
    lift = [{"check": "lifted", "obj": "cube_red", "dz": 0.1}, {"check": "unchanged", "except": ["cube_red"]}]
    assert choose_example(_task(checks=beside)) == "place"
    assert choose_example(_task(checks=pair_row)) == "line"
    assert choose_example(_task(checks=lift)) == "lift"


def test_learned_skills_the_sub_goals_call_are_listed_first():
    """A one-cube placement copied the three-cube skill retrieval ranked first although its sub-goal called a
    learned one-cube skill: the called learned skills lead the list; the rest keep retrieval order."""
    from rvlab.agents.subgoals import Decomposition, SubGoal
    from rvlab.agents.planner import build_prompt

    row = prompts.SkillInfo("arrange_three", params={"cube_names": ["cube_red"], "targets": [[0.4, 0.1]]},
                            description="Set three cubes down in a row.")
    place = prompts.SkillInfo("place_one", params={"cube_name": "cube_red", "target_xy": [0.5, 0.1]},
                              description="Set one cube down on the table.")
    task = TaskProposal.from_dict({"name": "t", "description": "Put cube_red at 0.37, 0.", "checks": [
        {"check": "near_xy", "obj": "cube_red", "xy": [0.37, 0.0]}]})
    steps = Decomposition([SubGoal(1, "cube_red", "place", [0.37, 0.0, 0.025], covered_by="place_one",
                                   call='skills.call("place_one", cube_name="cube_red", target_xy=[0.37, 0.0])')])
    text = build_prompt(task, scene(), [row, place], decomposition=steps)
    listed = text[text.index("## Skills you can call"):text.index("## Task")]
    assert listed.index("place_one(") < listed.index("arrange_three(")
    seeded = Decomposition([SubGoal(1, "cube_red", "place", [0.37, 0.0, 0.025], call="...")])
    text = build_prompt(task, scene(), [row, place], decomposition=seeded)
    listed = text[text.index("## Skills you can call"):text.index("## Task")]
    assert listed.index("arrange_three(") < listed.index("place_one(")  # the seed call: retrieval order kept


def test_when_one_learned_skill_does_every_sub_goal_the_example_calls_it_instead_of_a_loop():
    """Shown the flat pick-and-place loop, the 1.5B model copied the loop in every recorded task whose sub-goals
    offered one call of a learned skill: the example is then a skill that makes that one call (with the learned
    skill's own defaults, not this task's values); any other composite task keeps the loop example."""
    from rvlab.agents.subgoals import Decomposition, SubGoal
    from rvlab.agents.planner import build_prompt

    row = prompts.SkillInfo("arrange_in_row", params={"cube_names": ["cube_red", "cube_green"],
                                                      "targets": [[0.35, 0.11], [0.43, 0.11]]},
                            description="Set cubes down in a row.")
    task = TaskProposal.from_dict({"name": "t", "description": "Put cube_blue at 0.4, 0.2 and cube_yellow at 0.5, 0.2.", "checks": [
        {"check": "near_xy", "obj": "cube_blue", "xy": [0.4, 0.2]},
        {"check": "near_xy", "obj": "cube_yellow", "xy": [0.5, 0.2]}]})
    goals = [SubGoal(1, "cube_blue", "place", [0.4, 0.2, 0.025], covered_by="arrange_in_row"),
             SubGoal(2, "cube_yellow", "place", [0.5, 0.2, 0.025], covered_by="arrange_in_row")]
    whole = Decomposition(goals, whole_call='skills.call("arrange_in_row", cube_names=["cube_blue", "cube_yellow"], '
                                            'targets=[[0.4, 0.2], [0.5, 0.2]])', whole_by="arrange_in_row")
    example = prompts.sections(build_prompt(task, OBS, [SEED_SKILL, row], decomposition=whole))["good example"]
    assert 'skills.call("arrange_in_row", cube_names=cube_names, targets=targets)' in example
    assert 'cube_names=["cube_red", "cube_green"], targets=[[0.35, 0.11], [0.43, 0.11]]' in example
    assert "pick_and_place_cube" not in example and "cube_blue" not in example
    loop = prompts.sections(build_prompt(task, OBS, [SEED_SKILL, row], decomposition=Decomposition(goals)))
    assert 'skills.call("pick_and_place_cube"' in loop["good example"]


def test_a_names_list_that_swaps_a_task_object_for_another_is_refused_before_running():
    """The 1.5B model took a row's targets from the task but its names from the example's defaults: it moved a
    cube the task keeps and left the task's own. That runs wrongly, so validation names both objects."""
    row = TaskProposal.from_dict({"name": "row", "description": "Line up cube_red, cube_green and cube_yellow.", "checks": [
        {"check": "near_xy", "obj": o, "xy": [0.35, y]} for o, y in
        (("cube_red", -0.1), ("cube_green", 0.0), ("cube_yellow", 0.1))] + [
        {"check": "unchanged", "except": ["cube_red", "cube_green", "cube_yellow"]}]})
    wrong = '''SKILL_METADATA = {"name": "place_row", "description": "Set cubes at targets.", "tags": ["place"]}

def run(robot, cube_names=["cube_red", "cube_green", "cube_blue"], targets=[[0.35, -0.1], [0.35, 0.0], [0.35, 0.1]]):
    for name, target in zip(cube_names, targets):
        skills.call("pick_and_place_cube", cube_name=name, target_xy=target)
    return True
'''
    refused = pl.Planner.validate(wrong, row, OBS, [SEED_SKILL])
    assert any("cube_blue, which this task does not move" in p and "leaves out cube_yellow" in p
               for p in refused.problems), refused.problems
    right = pl.Planner.validate(wrong.replace('"cube_blue"]', '"cube_yellow"]'), row, OBS, [SEED_SKILL])
    assert right.problems == []
    assert pl.mover_problems({"cube_name": "cube_blue"}, row.checks) == []  # only a names-and-targets list
    # given the sub-goals' order, the refusal quotes the names to copy (told only where to look, the model did not)
    quoted = pl.mover_problems(refused.params, row.checks, ["cube_red", "cube_green", "cube_yellow"])
    assert quoted and quoted[0].endswith('use cube_names=["cube_red", "cube_green", "cube_yellow"], the sub-goals\' '
                                         'objects in their order')



def test_an_object_an_unchanged_check_keeps_is_never_one_the_skill_must_move():
    """One answer to "which objects move" (`checks.moving_objects`): a spacing names its reference object too,
    but with `unchanged` excepting only the other, the reference stays; the refusal must not ask to move it."""
    checks = [{"check": "spacing", "objs": ["cube_red", "cube_green"], "axis": "x", "distance": 0.1},
              {"check": "unchanged", "except": ["cube_red"]}]
    assert ck.moving_objects(checks) == ["cube_red"] and ck.moved_objects(checks) == ["cube_red", "cube_green"]
    assert ck.moving_objects(checks[:1]) == ["cube_red", "cube_green"]  # nothing kept: both may move
    kept_by_name = [checks[0], {"check": "unchanged", "objs": ["cube_green"]}]
    assert ck.moving_objects(kept_by_name) == ["cube_red"]
    (problem,) = pl.mover_problems({"cube_names": ["cube_blue", "cube_yellow"], "targets": [[0.5, 0.1], [0.6, 0.1]]},
                                   checks)
    assert "leaves out cube_red, which it must move" in problem and "cube_green" not in problem

def test_a_position_where_an_object_is_now_written_into_the_body_is_refused():
    """A stored 1.5B stack skill sent its cube to target_xy=[0.55, -0.1], where the bottom cube stood when it was
    learned: right on that layout only. run()'s defaults and the task's own targets are the task's numbers."""
    fixed = GOOD.replace("target_xy=[bottom[0], bottom[1]]", "target_xy=[0.55, -0.1]")  # cube_green is at [0.55, -0.1]
    problems = pl.Planner.validate(fixed, TASK, OBS, [SEED_SKILL]).problems
    assert any("[0.55, -0.1] is where cube_green is now" in p and 'get_object_position("cube_green")' in p
               for p in problems), problems
    assert pl.Planner.validate(GOOD, TASK, OBS, [SEED_SKILL]).problems == []
    swap = TaskProposal.from_dict({"name": "swap", "description": "Swap cube_red and cube_blue.", "checks": [
        {"check": "near_xy", "obj": "cube_red", "xy": [0.45, 0.0]}, {"check": "near_xy", "obj": "cube_blue", "xy": [0.45, -0.2]}]})
    body = fixed.replace("[0.55, -0.1]", "[0.45, 0.0]")  # where cube_blue is now, but the task's own target
    assert not any("is where" in p for p in pl.Planner.validate(body, swap, OBS, [SEED_SKILL]).problems)
    default = GOOD.replace('bottom_cube="cube_green"', 'bottom_cube="cube_green", spot=[0.55, -0.1]')
    assert not any("is where" in p for p in pl.Planner.validate(default, TASK, OBS, [SEED_SKILL]).problems)


def test_the_example_never_asks_for_parameters_the_sub_goals_do_not_give():
    """The 1.5B model blended the relative-placement example's body (run(top_cube, bottom_cube)) with sub-goal
    parameters cube_name, target_xy, target_z and failed on a KeyError: an example whose keywords are not among
    the asked ones is replaced by one whose are; one that computes the rest itself (a subset) is kept."""
    from test_agents_decompose import OBS, norm

    from rvlab.agents.decompose import decompose
    from rvlab.agents.subgoals import RELATIVE_KEYWORDS
    from rvlab.agents.planner import EXAMPLES, agreeing_example, build_prompt, choose_example, example_keywords

    absolute = ["cube_name", "target_xy", "target_z"]
    chosen = agreeing_example("stack", absolute)
    assert chosen != "stack" and set(example_keywords(chosen)) <= set(absolute)
    assert agreeing_example("box", absolute) == "box"  # a subset: it computes its target itself
    assert agreeing_example("lift", ["unheard_of"]) == "lift"  # nothing agrees: the kind stays
    assert all(example_keywords(name) for name in EXAMPLES)
    # one cube set on another that stays: the two names, which the relative example has
    on_top = norm([{"check": "on_top", "a": "cube_yellow", "b": "cube_blue"}])
    d = decompose(on_top, OBS)
    assert d.parameter_names() == list(RELATIVE_KEYWORDS)
    assert d.parameters() == 'top_cube="cube_yellow", bottom_cube="cube_blue"'
    assert choose_example(_task(checks=on_top), "matched", [s.action for s in d.subgoals], d.parameter_names()) == "stack"
    prompt = build_prompt(_task(checks=on_top), OBS, decomposition=d)
    example = prompt.split("## Good example", 1)[1].split("## Skills", 1)[0]
    assert 'def run(robot, top_cube="cube_red", bottom_cube="cube_green")' in example
    assert 'run() keyword parameters with this task\'s values (use them as the defaults): top_cube="cube_yellow"' in prompt
    # several sub-goals ask for names and targets, which the row and steps examples have
    row = decompose(norm([{"check": "in_box", "obj": "cube_green"}, {"check": "in_box", "obj": "cube_blue"}]), OBS)
    assert set(example_keywords(agreeing_example("box", row.parameter_names()))) <= set(row.parameter_names())


def test_names_and_targets_of_different_lengths_are_refused_with_the_sub_goals_targets():
    """The 1.5B model took two [x, y] spots from a description for three cubes: zip stopped at the shorter list
    and the third cube never moved. Refused before it runs, quoting the sub-goals' targets."""
    from test_agents_decompose import OBS, norm

    from rvlab.agents.decompose import decompose
    from rvlab.agents.skill_validation import pairing_problems

    checks = norm([{"check": "near_xy", "obj": "cube_red", "xy": [0.43, 0.11]},
                   {"check": "near_xy", "obj": "cube_green", "xy": [0.51, 0.11]},
                   {"check": "stack", "objs": ["cube_green", "cube_blue"]}])
    d = decompose(checks, OBS)
    code = ('SKILL_METADATA = {"name": "build_columns", "description": "d", "tags": []}\n\n'
            'def run(robot, cube_names=["cube_red", "cube_green", "cube_blue"], targets=[[0.43, 0.11], [0.51, 0.11]]):\n'
            '    return skills.call("pick_and_place_cube", cube_name=cube_names[0], target_xy=targets[0][:2])\n')
    skill = pl.Planner.validate(code, _task(checks=checks), OBS,
                                [SEED_SKILL], decomposition=d)
    (problem,) = [p for p in skill.problems if "entries for the 3 names" in p]
    assert "cube_blue would get no target" in problem
    assert json.dumps([g.target for g in d.subgoals]) in problem
    # equal lengths, and a single target pair, are fine
    assert pairing_problems({"cube_names": ["cube_red", "cube_blue"], "targets": [[0.4, 0.1], [0.5, 0.1]]}) == []
    assert pairing_problems({"cube_name": "cube_red", "target_xy": [0.5, 0.1]}) == []
    assert "own target" in pairing_problems({"names": ["cube_red", "cube_blue"], "spots": [[0.4, 0.1, 0.025]]})[0]


# ---- example_keywords: parsed once per text, a rewritten example read afresh ----

def test_example_keywords_follow_a_rewritten_example(tmp_path, monkeypatch):
    monkeypatch.setattr(config, "config_dir", lambda: tmp_path)
    examples = tmp_path / "prompts" / "examples"
    examples.mkdir(parents=True)
    path = examples / "place.py"
    path.write_text("def run(robot, cube_name='cube_red', target_xy=[0.5, 0.0]):\n    return True\n")
    assert planner.example_keywords("place") == ("cube_name", "target_xy")
    path.write_text("def run(robot, cube_name='cube_red'):\n    return True\n")  # same second, maybe same mtime
    assert planner.example_keywords("place") == ("cube_name",)
    path.write_text("def run(robot, cube_name=:\n")
    assert planner.example_keywords("place") == ()


def test_example_keywords_parse_each_text_once(monkeypatch):
    parsed: list[str] = []
    real = planner.parse_code
    monkeypatch.setattr(planner, "parse_code", lambda source: parsed.append(source) or real(source))
    planner._run_keywords.cache_clear()
    first = [planner.example_keywords(name) for name in planner.EXAMPLES]
    again = [planner.example_keywords(name) for name in planner.EXAMPLES]
    assert first == again and all(first)
    assert sorted(parsed) == sorted({prompts.load_example(name) for name in planner.EXAMPLES})
