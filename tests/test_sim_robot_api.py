"""Argument validation: every bad call gets a message saying what was wrong and what is allowed."""

import pytest

from rvlab.sim.robot_api import RobotAPI, RobotAPIError, SimBudgetExceeded
from rvlab.sim.world import World


@pytest.fixture(scope="module")
def api():
    w = World("tabletop")
    yield RobotAPI(w)
    w.close()


@pytest.mark.parametrize("call, pattern", [
    (lambda a: a.move_ee([float("nan"), 0, 0.2]), r"target_xyz\[0\] must be a finite number"),
    (lambda a: a.move_ee([0.5, 0.0]), r"list of three numbers \[x, y, z\]"),
    (lambda a: a.move_ee("0.5,0,0.2"), r"list of three numbers"),
    (lambda a: a.move_ee([0.5, 0, 0.2], pos_tolerance=-1), r"pos_tolerance = -1 is out of range; allowed"),
    (lambda a: a.move_ee([0.5, 0, 0.2], timeout_s=1e9), r"timeout_s = 1e\+09 is out of range"),
    (lambda a: a.move_ee([0.5, 0, 0.2], yaw="left"), r"yaw \(radians\) must be a number"),
    (lambda a: a.open_gripper(width=0.5), r"width = 0.5 is out of range; allowed 0 .. 0.08"),
    (lambda a: a.close_gripper(steps=10**9), r"steps = 1000000000 is out of range; allowed 1 .. 5000"),
    (lambda a: a.wait(steps=2.5), r"whole number of simulation steps"),
    (lambda a: a.wait(steps=True), r"must be a number"),
    (lambda a: a.get_object_position("blue"), r"unknown object 'blue'; objects are cube_red, cube_green, cube_blue, cube_yellow, box"),
    (lambda a: a.call("reset", [], {}), r"robot has no method 'reset'; methods are"),
])
def test_bad_arguments(api, call, pattern):
    with pytest.raises(RobotAPIError, match=pattern):
        call(api)


def test_plain_data_results(api):
    assert api.list_objects() == ["cube_red", "cube_green", "cube_blue", "cube_yellow", "box"]
    assert isinstance(api.get_ee_position(), list) and len(api.get_ee_position()) == 3
    assert api.get_object_pose("cube_red")["position"] == api.get_object_position("cube_red")
    assert api.get_box_position() == [0.5, 0.27, 0.006]
    assert api.get_object_position("box") == api.get_box_position()
    assert api.call("get_gripper_width") == pytest.approx(0.08, abs=0.001)


def test_log_is_captured_and_capped(api):
    api.begin_attempt()
    api.log("hello")
    api.log("x" * 10_000)
    assert api.logs[0] == "hello" and len(api.logs[1]) < 600


def test_sim_budget(api):
    api.begin_attempt(sim_budget_s=0.5)
    api.wait(100)
    with pytest.raises(SimBudgetExceeded, match="simulated-time budget"):
        api.wait(200)
        api.wait(200)


def test_no_box_scene_says_so():
    w = World("six_cubes")
    try:
        with pytest.raises(RobotAPIError, match="scene 'six_cubes' has no box"):
            RobotAPI(w).get_box_position()
    finally:
        w.close()


def test_a_fixture_named_where_an_object_belongs_is_said_to_be_a_fixture():
    """A small model asked robot.get_object_position for the drawer three attempts running: in a scene with
    fixtures, the planner's validation says what the name is and how it is read, not only 'unknown object'."""
    from rvlab.agents.skill_validation import validate_skill

    code = ('SKILL_METADATA = {"name": "open_it", "description": "Open the drawer.", "tags": []}\n\n'
            'def run(robot, drawer_name="drawer"):\n'
            '    x, y, z = robot.get_object_position(drawer_name)\n'
            '    return True\n')
    skill = validate_skill(code, known_objects=["cube_red"], known_fixtures=["drawer"])
    [problem] = [p for p in skill.problems if "'drawer'" in p]
    assert "get_handle_pose('drawer')" in problem and "unknown object" not in problem
    plain = validate_skill(code, known_objects=["cube_red"])  # a scene without fixtures: the name is unknown
    assert any("unknown object 'drawer'" in p for p in plain.problems)
