"""The held-out suite `scenes/suites/relational.toml`: tasks worded by relation on randomised layouts. It
loads, every task is valid for its scene and seed and not done yet, every task is achievable (a reference
solution run in the sandbox passes all its checks), the spots that only a distance from another object fixes
are clear, and no prompt, example or agent module names a suite task.

The reference solutions live here and nowhere else. They are relational like the tasks: each move names the
object it is relative to, and the reference skill reads where that object is when it runs.
"""

from __future__ import annotations

import re
from typing import Any

import pytest

from rvlab.goals import vocabulary as ck
from rvlab.tasks.taskfile import TaskSpec, load_task_file
from suite_support import (REPO, SCENES, assert_held_out, assert_no_solution_in, assert_off_ladder,
                           assert_reference_passes, assert_suite_found, assert_table_target_clear,
                           assert_valid_and_not_done, lab_fixture, prepared, scene_of, task_observation)

SUITE_PATH = REPO / "scenes" / "suites" / "relational.toml"
SUITE = load_task_file(SUITE_PATH)
TASKS: dict[str, TaskSpec] = {t.name: t for t in SUITE.tasks}
NAMES = list(TASKS)


# ------------------------------------------------------------------------------- reference solutions
# Moves run by REFERENCE_SKILL: {"obj", "on": other} (centred on other, resting on it), {"obj", "box": dx}
# (on the box floor, dx from its centre along x) or {"obj", "from": other, "dxy": [dx, dy]} (on the table,
# offset from other).

def _on(obj: str, other: str) -> dict[str, Any]:
    return {"obj": obj, "on": other}


def _box(obj: str, dx: float = 0.0) -> dict[str, Any]:
    return {"obj": obj, "box": dx}


def _from(obj: str, other: str, dx: float, dy: float) -> dict[str, Any]:
    return {"obj": obj, "from": other, "dxy": [dx, dy]}


SOLUTIONS: dict[str, list[dict[str, Any]]] = {
    "green_on_red": [_on("cube_green", "cube_red")],
    "stack_blue_on_yellow": [_on("cube_blue", "cube_yellow")],
    "tower_on_the_blue_cube": [_on("cube_green", "cube_blue"), _on("cube_red", "cube_green")],
    "yellow_and_red_into_the_box": [_box("cube_yellow", -0.032), _box("cube_red", 0.032)],
    "blue_in_box_yellow_on_it": [_box("cube_blue"), _on("cube_yellow", "cube_blue")],
    "red_on_green_and_blue_on_yellow": [_on("cube_red", "cube_green"), _on("cube_blue", "cube_yellow")],
    "tower_of_four_on_yellow": [_on("cube_red", "cube_yellow"), _on("cube_green", "cube_red"),
                                _on("cube_blue", "cube_green")],
    "yellow_beside_green": [_from("cube_yellow", "cube_green", 0.0, 0.12)],
    "stack_red_on_blue": [_on("cube_red", "cube_blue")],
    "red_on_blue_and_yellow_on_green": [_on("cube_red", "cube_blue"), _on("cube_yellow", "cube_green")],
    "tower_on_the_purple_cube": [_on("cube_orange", "cube_purple"), _on("cube_yellow", "cube_orange")],
    "tower_on_green_and_orange_on_purple": [_on("cube_red", "cube_green"), _on("cube_blue", "cube_red"),
                                            _on("cube_orange", "cube_purple")],
    "blue_and_yellow_in_a_row_after_red": [_from("cube_blue", "cube_red", 0.0, -0.12),
                                           _from("cube_yellow", "cube_red", 0.0, -0.24)],
    "black_cylinder_on_red_cube": [_on("cylinder_black", "cube_red")],
    "blue_cube_on_white_cylinder": [_on("cube_blue", "cylinder_white")],
    "green_cube_and_black_cylinder_in_box": [_box("cube_green", -0.032), _box("cylinder_black", 0.032)],
    "tower_on_the_green_cube": [_on("cylinder_white", "cube_green"), _on("cube_red", "cylinder_white")],
    "red_in_box_white_cylinder_on_it": [_box("cube_red"), _on("cylinder_white", "cube_red")],
    "white_cylinder_in_front_of_blue": [_from("cylinder_white", "cube_blue", -0.08, 0.0)],
}

REFERENCE_SKILL = '''
SKILL_METADATA = {"name": "relational_reference", "description": "Test-only reference moves.", "tags": []}

BOX_FLOOR = 0.006

def run(robot, moves=[]):
    ok = True
    for m in moves:
        obs = robot.get_observation()
        objects = obs["objects"]
        name = m["obj"]
        height = objects[name]["size"][2]
        if m.get("on"):
            below = objects[m["on"]]
            p = below["position"]
            xy, z = [p[0], p[1]], p[2] + below["size"][2] / 2 + height / 2
        elif "box" in m:
            b = obs["box"]["position"]
            xy, z = [b[0] + m["box"], b[1]], BOX_FLOOR + height / 2
        else:
            p = objects[m["from"]]["position"]
            xy, z = [p[0] + m["dxy"][0], p[1] + m["dxy"][1]], None
        if not skills.call("pick_and_place_cube", cube_name=name, target_xy=xy, target_z=z, target_yaw=0.0):
            robot.log("pick_and_place_cube reported a miss for " + name)
            ok = False
    return ok
'''


lab = lab_fixture(REFERENCE_SKILL)


# ----------------------------------------------------------------------------------------- 1. loads

def test_suite_loads_and_is_found_by_name():
    assert_suite_found("relational", SUITE, SUITE_PATH)


def test_no_task_is_a_ladder_task_or_an_offladder_task():
    assert_off_ladder(NAMES, ["offladder"])


def test_tasks_are_relational_on_randomised_layouts():
    """No description gives a coordinate and no check names a spot; every task has its own layout seed."""
    for task in SUITE.tasks:
        assert task.seed is not None, task.name
        assert not re.search(r"\d\.\d", task.description), f"{task.name}: {task.description!r}"
        for c in prepared(task).proposal.checks:
            assert not ({"xy", "xyz"} & set(c)), (task.name, c)
    scenes = [scene_of(t) for t in SUITE.tasks]
    assert set(scenes) == set(SCENES) and min(scenes.count(s) for s in SCENES) >= 5
    assert len({(scene_of(t), t.seed) for t in SUITE.tasks}) >= 12, "layouts vary across the suite"
    without = [t.name for t in SUITE.tasks if t.checks is None]
    assert len(without) == 2, without


@pytest.mark.parametrize("name", NAMES)
def test_task_is_valid_for_its_scene_and_not_done_yet(name):
    assert_valid_and_not_done(TASKS[name])


@pytest.mark.parametrize("name", [n for n, moves in SOLUTIONS.items() if any("from" in m for m in moves)])
def test_offset_spots_are_clear(name):
    """A spot fixed only by a distance from another object is inside the workspace and clear of what stays."""
    task = TASKS[name]
    obs = task_observation(task)
    checks = prepared(task).proposal.checks
    moved = {m["obj"] for m in SOLUTIONS[name]}
    for move in SOLUTIONS[name]:
        p = obs["objects"][move["from"]]["position"]
        assert_table_target_clear(obs, checks, move["obj"], (p[0] + move["dxy"][0], p[1] + move["dxy"][1]), moved)


# ------------------------------------------------------------------------------------ 2. achievable

def test_every_task_has_a_reference_solution():
    assert sorted(SOLUTIONS) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_reference_solution_passes_every_check(name, lab):
    assert_reference_passes(lab, TASKS[name], SOLUTIONS[name])


def test_a_wrong_solution_fails_a_check(lab):
    """The checks can fail: the right cube on the wrong support fails the task."""
    task = TASKS["green_on_red"]
    checks = prepared(task).proposal.checks
    result = lab.run(scene_of(task), [_on("cube_green", "cube_yellow")], task.seed)
    assert not all(r.passed for r in ck.evaluate_all(checks, result.pre, result.post))


# -------------------------------------------------------------------------------------- 3. held out

def test_no_prompt_or_agent_names_a_suite_task():
    assert_held_out(SUITE)


def test_reference_solutions_stay_in_this_file():
    assert_no_solution_in(SUITE_PATH)
