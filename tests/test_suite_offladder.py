"""The held-out suite `scenes/suites/offladder.toml`: it loads, every task is valid for its scene and not done
yet, every task is achievable (a reference solution run in the sandbox passes all its checks), and no prompt,
example or agent module names a suite task or one of its targets.

The reference solutions live here and nowhere else: the suite is held-out data that the prompts must never see.
"""

from __future__ import annotations

import re
from typing import Any

import pytest

from rvlab.agents.ladder import LADDER
from rvlab.tasks.taskfile import TaskSpec, load_task_file
from suite_support import (REPO, SCENES, assert_held_out, assert_no_solution_in, assert_off_ladder,
                           assert_reference_passes, assert_suite_found, assert_table_target_clear,
                           assert_valid_and_not_done, check_targets, lab_fixture, pair_pattern, prepared, scene_of,
                           task_observation)

SUITE_PATH = REPO / "scenes" / "suites" / "offladder.toml"

SUITE = load_task_file(SUITE_PATH)
TASKS: dict[str, TaskSpec] = {t.name: t for t in SUITE.tasks}
NAMES = list(TASKS)


# ------------------------------------------------------------------------------- reference solutions
# Each is a list of moves run by REFERENCE_SKILL: {"obj", "xy", "z" (centre height, None: on the table),
# "yaw"} through the seed skill pick_and_place_cube, or {"obj", "lift": dz} (grasp and hold dz higher).

Z1, Z2, Z3 = 0.075, 0.125, 0.175  # centre heights of the 2nd, 3rd, 4th 5 cm object of a column
BOX_TABLETOP = (0.5, 0.27)
BOX_CYLINDERS = (0.55, 0.26)
BOX_Z = 0.006 + 0.025  # box floor top + half an object


def _m(obj: str, x: float, y: float, z: float | None = None, yaw: float = 0.0) -> dict[str, Any]:
    return {"obj": obj, "xy": [x, y], "z": z, "yaw": yaw}


SOLUTIONS: dict[str, list[dict[str, Any]]] = {
    # tabletop: red (0.45, -0.2), green (0.55, -0.1), blue (0.45, 0.0), yellow (0.6, 0.08), box (0.5, 0.27)
    "lift_the_green_cube": [{"obj": "cube_green", "lift": 0.12}],
    "yellow_cube_to_the_right": [_m("cube_yellow", 0.65, -0.25)],
    "yellow_on_top_of_blue": [_m("cube_yellow", 0.45, 0.0, Z1)],
    "red_next_to_blue": [_m("cube_red", 0.37, 0.0)],
    "green_and_blue_in_box": [_m("cube_green", BOX_TABLETOP[0] - 0.032, BOX_TABLETOP[1], BOX_Z),
                              _m("cube_blue", BOX_TABLETOP[0] + 0.032, BOX_TABLETOP[1], BOX_Z)],
    "red_in_box_green_on_top": [_m("cube_red", *BOX_TABLETOP, BOX_Z), _m("cube_green", *BOX_TABLETOP, BOX_Z + 0.05)],
    "mirror_red_and_green": [_m("cube_red", 0.35, -0.15), _m("cube_green", 0.35, 0.15)],
    "swap_red_and_blue": [_m("cube_red", 0.35, -0.1), _m("cube_blue", 0.45, -0.2), _m("cube_red", 0.45, 0.0)],
    "red_green_yellow_line_along_y": [_m("cube_red", 0.35, -0.1), _m("cube_green", 0.35, 0.0),
                                      _m("cube_yellow", 0.35, 0.1)],
    "tower_of_red_green_yellow": [_m("cube_red", 0.62, -0.28), _m("cube_green", 0.62, -0.28, Z1),
                                  _m("cube_yellow", 0.62, -0.28, Z2)],
    "blue_beside_the_box": [_m("cube_blue", 0.35, 0.3)],
    "yellow_behind_green": [_m("cube_yellow", 0.63, -0.1)],
    "tower_of_all_four_cubes": [_m("cube_red", 0.36, -0.3), _m("cube_blue", 0.36, -0.3, Z1),
                                _m("cube_green", 0.36, -0.3, Z2), _m("cube_yellow", 0.36, -0.3, Z3)],
    # six_cubes: red, green, blue at y -0.25 and yellow, purple, orange at y 0.25, x 0.4 / 0.5 / 0.6
    "stack_purple_on_orange": [_m("cube_purple", 0.6, 0.25, Z1)],
    "swap_yellow_and_orange": [_m("cube_yellow", 0.45, 0.0), _m("cube_orange", 0.4, 0.25),
                               _m("cube_yellow", 0.6, 0.25)],
    "reverse_rainbow_row_along_y": [_m("cube_purple", 0.5, -0.15), _m("cube_blue", 0.5, -0.05),
                                    _m("cube_green", 0.5, 0.05), _m("cube_yellow", 0.5, 0.15)],
    "two_towers_of_three": [_m("cube_red", 0.42, 0.0), _m("cube_green", 0.42, 0.0, Z1), _m("cube_blue", 0.42, 0.0, Z2),
                            _m("cube_yellow", 0.58, 0.0), _m("cube_purple", 0.58, 0.0, Z1),
                            _m("cube_orange", 0.58, 0.0, Z2)],
    "mirror_green_and_purple": [_m("cube_green", 0.36, -0.1), _m("cube_purple", 0.36, 0.1)],
    # cubes_and_cylinders: red (0.42, -0.22), green (0.55, -0.15), blue (0.42, -0.05),
    # cylinder_white (0.6, 0.02), cylinder_black (0.4, 0.1), box (0.55, 0.26)
    "black_cylinder_to_the_front": [_m("cylinder_black", 0.62, -0.3)],
    "lift_white_cylinder": [{"obj": "cylinder_white", "lift": 0.1}],
    "white_cylinder_on_blue_cube": [_m("cylinder_white", 0.42, -0.05, Z1)],
    "green_cube_on_black_cylinder": [_m("cube_green", 0.4, 0.1, Z1)],
    "both_cylinders_in_box": [_m("cylinder_white", BOX_CYLINDERS[0] - 0.032, BOX_CYLINDERS[1], BOX_Z),
                              _m("cylinder_black", BOX_CYLINDERS[0] + 0.032, BOX_CYLINDERS[1], BOX_Z)],
    "cube_cylinder_cube_row": [_m("cylinder_white", 0.65, 0.0), _m("cube_red", 0.65, -0.1), _m("cube_green", 0.65, 0.1)],
    "cube_cylinder_cube_tower": [_m("cube_red", 0.64, -0.3), _m("cylinder_black", 0.64, -0.3, Z1),
                                 _m("cube_blue", 0.64, -0.3, Z2)],
}

REFERENCE_SKILL = '''
import math

SKILL_METADATA = {"name": "offladder_reference", "description": "Test-only reference moves.", "tags": []}

def run(robot, moves=[]):
    ok = True
    for m in moves:
        name = m["obj"]
        if m.get("lift"):
            obj = robot.get_observation()["objects"][name]
            p = obj["position"]
            yaw = None
            if obj["shape"] == "box":
                quarter = math.pi / 2
                yaw = (obj["yaw"] + quarter / 2) % quarter - quarter / 2
            robot.open_gripper(0.08)
            robot.move_ee([p[0], p[1], p[2] + 0.1], pos_tolerance=0.003, yaw=yaw)
            robot.move_ee([p[0], p[1], p[2]], pos_tolerance=0.003)
            if not robot.close_gripper():
                robot.log("grasp of " + name + " failed")
                return False
            robot.move_ee([p[0], p[1], p[2] + m["lift"]], pos_tolerance=0.003)
            robot.wait(60)
            continue
        if not skills.call("pick_and_place_cube", cube_name=name, target_xy=m["xy"], target_z=m["z"],
                           target_yaw=m["yaw"]):
            robot.log("pick_and_place_cube reported a miss for " + name)
            ok = False
    return ok
'''


# ----------------------------------------------------------------------------------------- fixtures

lab = lab_fixture(REFERENCE_SKILL)


# ----------------------------------------------------------------------------------------- 1. loads

def test_suite_loads_and_is_found_by_name():
    assert_suite_found("offladder", SUITE, SUITE_PATH)


def test_no_task_is_a_ladder_task():
    ladder = [key for key, _ in LADDER]
    for name in NAMES:
        base = re.sub(r"_round\d+$", "", name)
        assert base not in ladder, f"{name} is the ladder task {base}"
    assert_off_ladder(NAMES)


def test_suite_mixes_scenes_difficulties_and_check_origins():
    scenes = [scene_of(t) for t in SUITE.tasks]
    assert set(scenes) == set(SCENES)
    assert scenes.count("tabletop") > len(scenes) / 2, "most tasks are on the default tabletop"
    assert min(scenes.count(s) for s in SCENES) >= 3
    difficulties = {t.difficulty for t in SUITE.tasks}
    assert None not in difficulties and min(difficulties) == 1 and max(difficulties) == 8
    assert all(t.seed is None for t in SUITE.tasks), "targets are validated for the fixed layouts only"
    without = [t.name for t in SUITE.tasks if t.checks is None]
    assert 2 <= len(without) <= 3, without


@pytest.mark.parametrize("name", NAMES)
def test_task_is_valid_for_its_scene_and_not_done_yet(name):
    assert_valid_and_not_done(TASKS[name])


def _table_targets(checks: list[dict[str, Any]]) -> list[tuple[str, list[float]]]:
    """near_xy/at targets of objects that end on the table (not the upper levels of a column)."""
    upper = {o for c in checks if c["check"] == "stack" for o in c["objs"][1:]}
    upper |= {c["a"] for c in checks if c["check"] == "on_top"}
    return [(c["obj"], c["xy"] if c["check"] == "near_xy" else c["xyz"][:2]) for c in checks
            if c["check"] in ("near_xy", "at") and c["obj"] not in upper]


@pytest.mark.parametrize("name", NAMES)
def test_table_targets_keep_finger_clearance_from_what_stays(name):
    """Targets inside the workspace, with the open fingers' clearance (3 cm along x, 5 cm along y) from every
    object the task leaves where it is, and clear of the box."""
    task = TASKS[name]
    obs = task_observation(task)
    checks = prepared(task).proposal.checks
    for obj, xy in _table_targets(checks):
        assert_table_target_clear(obs, checks, obj, xy)


# ------------------------------------------------------------------------------------ 2. achievable

def test_every_task_has_a_reference_solution():
    assert sorted(SOLUTIONS) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_reference_solution_passes_every_check(name, lab):
    assert_reference_passes(lab, TASKS[name], SOLUTIONS[name])


# -------------------------------------------------------------------------------------- 3. held out

def test_no_prompt_or_agent_names_a_suite_task_or_target():
    assert len(check_targets(SUITE)) >= 10
    assert_held_out(SUITE)


def test_number_pattern_matches_the_usual_spellings():
    p = pair_pattern(0.35, 0.0)
    assert re.search(p, "[0.35, 0.0]") and re.search(p, "(0.350,0)") and re.search(p, "0.35, 0.00")
    assert not re.search(p, "[0.355, 0.0]") and not re.search(p, "[0.35, 0.01]") and not re.search(p, "10.35, 0.0")
    q = pair_pattern(0.62, -0.28)
    assert re.search(q, "[0.62, -0.28]") and not re.search(q, "[0.62, 0.28]")


def test_reference_solutions_stay_in_this_file():
    assert_no_solution_in(SUITE_PATH)
