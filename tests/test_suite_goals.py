"""The held-out suite `scenes/suites/goals.toml`: tasks stated as goals without spots (a row somewhere, a lift,
further than, higher than). It loads, every task is valid for its scene and seed and not done yet, no check
gives a moved object a target (the suite's point: when it was written the decomposition computed no sub-goal
for any of them, and the skill had to choose the geometry; since then it chooses spots for rows and orders, and
the objects at those spots meet the checks), every task is achievable (a reference solution run in the sandbox passes all its checks),
the reference's spots are clear, and no prompt, example or agent module names a suite task.

The reference solutions live here and nowhere else; their spots are chosen by hand for each task's layout.
"""

from __future__ import annotations

import copy
import re
from typing import Any

import pytest

from rvlab.agents.decompose import decompose
from rvlab.goals import vocabulary as ck
from rvlab.tasks.taskfile import TaskSpec, load_task_file
from suite_support import (REPO, SCENES, assert_held_out, assert_no_solution_in, assert_off_ladder,
                           assert_reference_passes, assert_suite_found, assert_table_target_clear,
                           assert_valid_and_not_done, lab_fixture, prepared, scene_of, task_observation)

SUITE_PATH = REPO / "scenes" / "suites" / "goals.toml"
SUITE = load_task_file(SUITE_PATH)
TASKS: dict[str, TaskSpec] = {t.name: t for t in SUITE.tasks}
NAMES = list(TASKS)
OTHER_SUITES = ("offladder", "relational")


# ------------------------------------------------------------------------------- reference solutions
# Moves run by REFERENCE_SKILL, in order: {"obj", "xy": [x, y]} (on the table there), {"obj", "on": other}
# (centred on other, resting on it) or {"obj", "lift": dz} (grasped and held dz above where it was).

def _at(obj: str, x: float, y: float) -> dict[str, Any]:
    return {"obj": obj, "xy": [x, y]}


def _on(obj: str, other: str) -> dict[str, Any]:
    return {"obj": obj, "on": other}


def _lift(obj: str, dz: float) -> dict[str, Any]:
    return {"obj": obj, "lift": dz}


SOLUTIONS: dict[str, list[dict[str, Any]]] = {
    "red_green_blue_in_a_row_along_y": [_at("cube_red", 0.64, -0.2), _at("cube_green", 0.64, -0.1),
                                        _at("cube_blue", 0.64, 0.0)],
    "lift_the_yellow_cube": [_lift("cube_yellow", 0.12)],
    "green_right_of_blue": [_at("cube_green", 0.62, -0.25)],
    "yellow_and_red_side_by_side_along_x": [_at("cube_yellow", 0.36, 0.25), _at("cube_red", 0.44, 0.25)],
    "all_four_cubes_in_a_row_along_x": [_at("cube_red", 0.38, 0.25), _at("cube_green", 0.46, 0.25),
                                        _at("cube_blue", 0.54, 0.25), _at("cube_yellow", 0.62, 0.25)],
    "yellow_higher_than_red": [_on("cube_yellow", "cube_red")],
    "purple_orange_red_green_row": [_at("cube_red", 0.52, -0.06), _at("cube_orange", 0.44, -0.06),
                                    _at("cube_purple", 0.36, -0.06), _at("cube_green", 0.6, -0.06)],
    "lift_the_orange_cube": [_lift("cube_orange", 0.17)],
    "blue_and_yellow_in_a_row_along_y": [_at("cube_blue", 0.35, -0.2), _at("cube_yellow", 0.35, -0.08)],
    "red_further_than_green": [_at("cube_red", 0.62, 0.05)],
    "purple_higher_than_orange": [_on("cube_purple", "cube_orange")],
    "cylinders_in_a_row_along_y": [_at("cylinder_black", 0.64, 0.0), _at("cylinder_white", 0.64, -0.12)],
    "lift_the_black_cylinder": [_lift("cylinder_black", 0.1)],
    "three_cubes_in_a_row_along_x": [_at("cube_red", 0.36, -0.1), _at("cube_green", 0.44, -0.1),
                                     _at("cube_blue", 0.52, -0.1)],
    "blue_nearer_than_white_cylinder": [_at("cube_blue", 0.34, -0.1)],
    "green_higher_than_red": [_on("cube_green", "cube_red")],
}

REFERENCE_SKILL = '''
import math

SKILL_METADATA = {"name": "goals_reference", "description": "Test-only reference moves.", "tags": []}

def lift(robot, name, dz):
    obj = robot.get_observation()["objects"][name]
    x, y, z = obj["position"]
    yaw = (obj["yaw"] + math.pi / 4) % (math.pi / 2) - math.pi / 4
    robot.open_gripper(0.08)
    if not robot.move_ee([x, y, z + 0.1], pos_tolerance=0.003, yaw=yaw) or not robot.move_ee([x, y, z], pos_tolerance=0.003):
        return False
    if not robot.close_gripper():
        return False
    robot.move_ee([x, y, z + dz + 0.02], pos_tolerance=0.003)
    return robot.get_object_position(name)[2] - z >= dz

def run(robot, moves=[]):
    ok = True
    for m in moves:
        name = m["obj"]
        if "lift" in m:
            if not lift(robot, name, m["lift"]):
                robot.log("lift reported a miss for " + name)
                ok = False
            continue
        objects = robot.get_observation()["objects"]
        if m.get("on"):
            below = objects[m["on"]]
            p = below["position"]
            xy, z = [p[0], p[1]], p[2] + below["size"][2] / 2 + objects[name]["size"][2] / 2
        else:
            xy, z = m["xy"], None
        if not skills.call("pick_and_place_cube", cube_name=name, target_xy=xy, target_z=z, target_yaw=0.0):
            robot.log("pick_and_place_cube reported a miss for " + name)
            ok = False
    return ok
'''


lab = lab_fixture(REFERENCE_SKILL)


# ----------------------------------------------------------------------------------------- 1. loads

def test_suite_loads_and_is_found_by_name():
    assert_suite_found("goals", SUITE, SUITE_PATH)


def test_no_task_is_a_ladder_task_or_in_another_suite():
    assert_off_ladder(NAMES, OTHER_SUITES)


def test_tasks_state_goals_without_spots_on_randomised_layouts():
    """No description gives a coordinate, no check names a spot or a support, every task has its own seed,
    and every scene hosts at least five tasks."""
    for task in SUITE.tasks:
        assert task.seed is not None, task.name
        assert not re.search(r"\d\.\d", task.description), f"{task.name}: {task.description!r}"
        for c in prepared(task).proposal.checks:
            assert c["check"] not in ("at", "near_xy", "on_top", "in_box", "stack", "height_of"), (task.name, c)
    scenes = [scene_of(t) for t in SUITE.tasks]
    assert set(scenes) == set(SCENES) and min(scenes.count(s) for s in SCENES) >= 5


@pytest.mark.parametrize("name", NAMES)
def test_task_is_valid_for_its_scene_and_not_done_yet(name):
    assert_valid_and_not_done(TASKS[name])


@pytest.mark.parametrize("name", NAMES)
def test_the_spots_the_decomposition_chooses_meet_the_checks(name):
    """No check gives a spot; the decomposition chooses them (rows at free spots, past or on the other object),
    and the objects at those spots meet every check. A lift is no sub-goal: it stays the skill's."""
    task = TASKS[name]
    obs = task_observation(task)
    checks = prepared(task).proposal.checks
    decomposition = decompose(checks, obs)
    if any(c["check"] == "lifted" for c in checks):
        assert decomposition.subgoals == [] and "lifted(" in decomposition.notes[0]
        return
    assert decomposition.subgoals and decomposition.notes == [], decomposition.to_dict()
    post = copy.deepcopy(obs)
    for step in decomposition.subgoals:
        post["objects"][step.obj]["position"] = list(step.target)
    results = ck.evaluate_all(checks, obs, post)
    assert all(r.passed for r in results), ck.format_results(results)


@pytest.mark.parametrize("name", [n for n, moves in SOLUTIONS.items() if any("xy" in m for m in moves)])
def test_reference_spots_are_clear(name):
    """Every spot the reference chooses is in the workspace and clear of what the task leaves where it is."""
    task = TASKS[name]
    obs = task_observation(task)
    checks = prepared(task).proposal.checks
    for move in SOLUTIONS[name]:
        if "xy" in move:
            assert_table_target_clear(obs, checks, move["obj"], move["xy"])


# ------------------------------------------------------------------------------------ 2. achievable

def test_every_task_has_a_reference_solution():
    assert sorted(SOLUTIONS) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_reference_solution_passes_every_check(name, lab):
    assert_reference_passes(lab, TASKS[name], SOLUTIONS[name])


def test_a_wrong_solution_fails_a_check(lab):
    """The checks can fail: a row 2 cm too tight fails its spacing."""
    task = TASKS["yellow_and_red_side_by_side_along_x"]
    checks = prepared(task).proposal.checks
    result = lab.run(scene_of(task), [_at("cube_yellow", 0.36, 0.25), _at("cube_red", 0.42, 0.25)], task.seed)
    results = ck.evaluate_all(checks, result.pre, result.post)
    assert [r.name for r in results if not r.passed] == ["spacing"], ck.format_results(results)


# -------------------------------------------------------------------------------------- 3. held out

def test_no_prompt_or_agent_names_a_suite_task():
    assert_held_out(SUITE)


def test_reference_solutions_stay_in_this_file():
    assert_no_solution_in(SUITE_PATH)
