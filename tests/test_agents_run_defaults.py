"""run()'s defaults that contradict the sub-goals' values are mended in place (rvlab.agents.run_defaults)."""

from __future__ import annotations

from rvlab.agents.decompose import decompose
from rvlab.agents.run_defaults import mend_run_defaults, parameter_values
from rvlab.skillcode import parse_code

OBS = {"objects": {
    "cube_red": {"position": [0.5, -0.2, 0.025], "size": [0.05, 0.05, 0.05], "yaw": 0.0, "shape": "box"},
    "cube_green": {"position": [0.55, -0.1, 0.025], "size": [0.05, 0.05, 0.05], "yaw": 0.0, "shape": "box"},
}}
ON_TOP = [{"check": "on_top", "a": "cube_green", "b": "cube_red", "tol": 0.01},
          {"check": "unchanged", "except": ["cube_green"], "tol": 0.01}]

# The shape the 1.5B model wrote: the planner example copied with the example's defaults.
COPIED = '''import math

SKILL_METADATA = {"name": "stack_cubes", "description": "Set one cube on another.", "tags": ["stack"]}

def run(robot, top_cube="cube_red", bottom_cube="cube_green"):  # the example's objects
    bottom = robot.get_object_position(bottom_cube)
    return skills.call("pick_and_place_cube", cube_name=top_cube, target_xy=[bottom[0], bottom[1]], target_z=0.075)
'''


def defaults(source: str) -> dict:
    return {p.name: p.literal for p in parse_code(source).run.params}


def test_the_sub_goals_line_parses_to_its_values():
    values = parameter_values(decompose(ON_TOP, OBS).parameters())
    assert values == {"top_cube": "cube_green", "bottom_cube": "cube_red"}
    assert parameter_values("") == {} and parameter_values("not a call (") == {}


def test_copied_example_defaults_become_the_tasks_values_and_nothing_else_changes():
    values = parameter_values(decompose(ON_TOP, OBS).parameters())
    mended, notes = mend_run_defaults(COPIED, values)
    assert defaults(mended) == {"top_cube": "cube_green", "bottom_cube": "cube_red"}
    assert mended == COPIED.replace('top_cube="cube_red", bottom_cube="cube_green"',
                                    'top_cube="cube_green", bottom_cube="cube_red"')
    assert len(notes) == 2 and 'top_cube="cube_red"' in notes[0] and 'top_cube="cube_green"' in notes[0]


def test_lists_of_names_and_targets_are_mended_as_wholes():
    source = ('def run(robot, *, cube_names=["cube_red"], targets=[[0.4, 0.1, 0.025], [0.4, 0.2]], speed=1.0):\n'
              '    return True\n')
    values = {"cube_names": ["cube_green", "cube_red"], "targets": [[0.4, 0.1, 0.025], [0.4, 0.2, 0.025]]}
    mended, notes = mend_run_defaults(source, values)
    assert defaults(mended) == {**values, "speed": 1.0}
    assert len(notes) == 2


def test_agreeing_rounding_computed_and_other_kinds_are_left_alone():
    values = {"targets": [[0.4, 0.1, 0.025]], "top_cube": "cube_green", "bottom_cube": "cube_red", "n": 3}
    source = ('def run(robot, targets=[[0.40004, 0.1, 0.025]], top_cube=None, bottom_cube=NAMES[0], n=2):\n'
              '    return True\n')
    assert mend_run_defaults(source, values) == (source, [])
    assert mend_run_defaults("def run(robot:\n", values) == ("def run(robot:\n", [])
    assert mend_run_defaults("x = 1\n", values) == ("x = 1\n", [])
    assert mend_run_defaults(COPIED, {}) == (COPIED, [])


def test_a_mend_keeps_other_characters_on_the_line_even_after_non_ascii_text():
    source = 'def run(robot, top_cube="cube_red"):  # é\n    """Würfel."""\n    return True\n'
    source = 'PREFIX = "ü"\n' + source
    mended, notes = mend_run_defaults(source, {"top_cube": "cube_green"})
    assert mended == source.replace('"cube_red"', '"cube_green"') and len(notes) == 1


def test_the_planner_mends_the_models_code_and_says_so_but_a_persons_code_is_validated_as_written():
    from test_agents_support import SEED_SKILL, FakeLLM, scripted_settings

    from rvlab.agents import planner as pl
    from rvlab.agents.curriculum import TaskProposal

    task = TaskProposal(name="some_task", description="Put cube_green on cube_red.", success_criteria="",
                        checks=ON_TOP, difficulty=2)
    decomposition = decompose(ON_TOP, OBS)
    llm = FakeLLM({"planner": ["```python\n" + COPIED + "```"]})
    result = pl.Planner(llm, scripted_settings()).plan(task, OBS, [SEED_SKILL], decomposition=decomposition)
    assert result.skill.params == {"top_cube": "cube_green", "bottom_cube": "cube_red"}
    assert len(result.mends) == 2 and all("not this task's value" in m for m in result.mends)
    edited = pl.Planner.validate(COPIED, task, OBS, [SEED_SKILL], decomposition=decomposition)
    assert edited.code == COPIED and edited.params == {"top_cube": "cube_red", "bottom_cube": "cube_green"}


def test_a_single_moves_figures_are_mended_numbers_and_all_and_sub_goal_numbers_are_not():
    """A task whose one move is a turn (or a joint carry, a push): the copied example's default angle becomes
    the task's angle. A number beside sub-goals (a target_z) stays the model's, as it always was."""
    import random

    from rvlab.goals.generate import draw_fixture_goal

    obs = draw_fixture_goal(random.Random(3)).observation
    cube = next(n for n, o in obs["objects"].items() if o["shape"] == "box" and o["size"][0] == o["size"][1])
    d = decompose([{"check": "turned_by", "obj": cube, "angle": 1.5708, "tol": 0.1}], obs)
    assert d.move_figures() and d.parameter_names() == ["cube_name", "angle"]
    copied = f'def run(robot, cube_name="{cube}", angle=0.5):\n    return True\n'
    mended, notes = mend_run_defaults(copied, parameter_values(d.parameters()), numbers=d.move_figures())
    assert defaults(mended) == {"cube_name": cube, "angle": 1.5708} and len(notes) == 1
    placed = decompose(ON_TOP, OBS)
    assert not placed.move_figures()
    source = 'def run(robot, cube_name="cube_green", target_z=0.09):\n    return True\n'
    assert mend_run_defaults(source, {"cube_name": "cube_green", "target_z": 0.075},
                             numbers=placed.move_figures()) == (source, [])
