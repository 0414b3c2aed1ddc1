"""Drawers, lids, a block to push and cubes to turn: scene data, observations, the robot API and real physics.

Every physical outcome below comes from a scripted sequence of robot API calls (rvlab.sim.reference_motions)
stepping real PyBullet physics: nothing sets a joint or a pose.
"""

import math
from pathlib import Path

import pytest

from rvlab.sim import reference_motions as rm
from rvlab.sim.robot_api import RobotAPI, RobotAPIError
from rvlab.sim.scene import WORKSPACE_X, WORKSPACE_Y, SceneError, load_scene, parse_scene
from rvlab.sim.world import World

BASE = """
[scene]
name = "t"
[[objects]]
name = "cube_a"
shape = "box"
size = [0.05, 0.05, 0.05]
position = [0.34, 0.3]
"""
DRAWER = """
[[drawers]]
name = "drawer"
position = [0.6, -0.2]
"""
LID_BOX = """
[[lid_boxes]]
name = "chest"
position = [0.6, 0.22]
"""


@pytest.fixture(scope="module")
def workshop():
    world = World("workshop")
    yield world, RobotAPI(world)
    world.close()


# --- scene data --------------------------------------------------------------------------------------------


def test_workshop_declares_a_drawer_a_lidded_box_a_wide_block_and_cubes():
    spec = load_scene("workshop")
    assert [d.name for d in spec.drawers] == ["drawer"] and [b.name for b in spec.lid_boxes] == ["chest"]
    block = spec.object("block")
    assert 0.1 <= min(block.size[:2]) <= 0.14  # wider than the open fingers (0.08 m)
    assert sum(1 for o in spec.objects if o.size == (0.05, 0.05, 0.05)) >= 3
    joints = {f["joint"]["name"]: f["joint"]["type"] for f in spec.to_dict()["fixtures"]}
    assert joints == {"drawer": "prismatic", "chest_lid": "revolute"}


def test_old_scenes_have_no_fixture_key_and_the_old_method_list():
    assert "fixtures" not in load_scene("tabletop").to_dict()
    with World("tabletop") as world:
        assert "articulated" not in world.observation()
        assert RobotAPI(world).METHODS == RobotAPI.METHODS


@pytest.mark.parametrize("seed", range(8))
def test_seeded_workshop_layouts_stay_in_reach_and_apart(seed):
    spec = load_scene("workshop", seed)
    placed = [(*o.position, o.footprint_radius) for o in spec.objects]
    placed += [(*f.footprint_centre(), f.footprint_radius) for f in spec.fixtures]
    for i, (x, y, r) in enumerate(placed):
        assert WORKSPACE_X[0] <= x <= WORKSPACE_X[1] and WORKSPACE_Y[0] <= y <= WORKSPACE_Y[1]
        for ox, oy, orad in placed[:i]:
            assert math.hypot(x - ox, y - oy) >= r + orad + spec.layout.min_clearance - 1e-9


@pytest.mark.parametrize("extra, field, allowed", [
    (DRAWER + "limits = [0.1, 0.05]\n", r"drawers\[0\]\.limits", "0 <= low < high"),
    (DRAWER + "handle_position = [0.02, 0.0, 0.0]\n", r"drawers\[0\]\.handle_position", "inside the drawer"),
    (DRAWER + "hinge = 1\n", r"drawers\[0\]\.hinge", "unknown field; allowed"),
    (DRAWER + "size = [0.5, 0.2, 0.1]\n", r"drawers\[0\]\.size", "max 0.3 m"),
    (LID_BOX + "limits = [0.0, 4.0]\n", r"lid_boxes\[0\]\.limits", "high <= 3.14159"),
    (LID_BOX + "handle_size = [0.05, 0.09, 0.04]\n", r"lid_boxes\[0\]\.handle_size", "cannot be grasped"),
    (LID_BOX + 'color = "pink"\n', r"lid_boxes\[0\]\.color", "not one of"),
    ("drawers = 3\n" + BASE, "drawers", "array of tables"),
])
def test_bad_fixture_fields_are_one_line_errors_naming_file_and_field(extra, field, allowed):
    text = extra if extra.startswith("drawers =") else BASE + extra
    with pytest.raises(SceneError, match=rf"x\.toml: {field}: .*{allowed}") as info:
        parse_scene(text, Path("x.toml"))
    assert "\n" not in str(info.value)


def test_a_fixture_overlapping_an_object_is_rejected():
    with pytest.raises(SceneError, match=r"x\.toml: drawer\.position: overlaps cube_a"):
        parse_scene(BASE + DRAWER.replace("[0.6, -0.2]", "[0.45, 0.25]"), Path("x.toml"))


# --- observation and API -----------------------------------------------------------------------------------


def test_observation_carries_joint_states_and_the_api_offers_no_joint_setter(workshop):
    world, api = workshop
    world.reset()
    art = world.observation()["articulated"]
    assert art["drawer"]["joint_position"] == pytest.approx(0.0, abs=1e-3)
    assert art["drawer"]["open_fraction"] == pytest.approx(0.0, abs=0.01)
    assert art["chest"]["kind"] == "lid_box" and art["chest"]["limits"] == [0.0, 1.9]
    assert set(api.METHODS) - set(RobotAPI.METHODS) == set(RobotAPI.FIXTURE_METHODS)
    assert not any("set" in m or "joint" in m and m != "get_joint_state" for m in api.METHODS)
    assert api.list_fixtures() == ["drawer", "chest"]
    with pytest.raises(RobotAPIError, match="unknown drawer or lidded box 'shelf'; they are drawer, chest"):
        api.get_joint_state("shelf")
    with pytest.raises(RobotAPIError, match=r"max_force \(newtons\) = 0 is out of range; allowed 1 .. 200"):
        api.move_ee_linear([0.4, 0.0, 0.2], max_force=0)
    with pytest.raises(RobotAPIError, match=r"speed \(m/s\) = 2 is out of range"):
        api.move_ee_linear([0.4, 0.0, 0.2], speed=2)


def test_a_guarded_move_stops_on_the_table(workshop):
    world, api = workshop
    world.reset()
    api.move_ee([0.45, -0.05, 0.1])
    out = api.move_ee_linear([0.45, -0.05, 0.0], max_force=20.0)  # the fingertips meet the table first
    assert not out["reached"] and out["stopped"] in ("force", "blocked") and out["contact"]
    assert out["position"][2] > 0.0


# --- physics -----------------------------------------------------------------------------------------------


def test_pulling_the_handle_opens_the_drawer_and_pushing_closes_it(workshop):
    world, api = workshop
    world.reset()
    opened = rm.open_drawer(api, "drawer")
    assert opened.open_fraction > 0.8
    assert world.observation()["articulated"]["drawer"]["open_fraction"] > 0.8
    closed = rm.close_drawer(api, "drawer")
    assert closed.open_fraction < 0.05


def test_the_drawer_stays_shut_when_nothing_pulls_it(workshop):
    world, api = workshop
    world.reset()
    api.wait(480)
    assert api.get_joint_state("drawer")["position"] == pytest.approx(0.0, abs=1e-3)


def test_the_lid_opens_round_its_hinge_and_closes_again(workshop):
    world, api = workshop
    world.reset()
    assert rm.open_lid(api, "chest").ok
    assert api.get_joint_state("chest")["position"] > 1.0
    assert rm.close_lid(api, "chest").open_fraction < 0.03


def test_the_wide_block_slides_ten_centimetres_when_pushed(workshop):
    world, api = workshop
    world.reset()
    before = api.get_object_position("block")
    out = rm.push_object(api, "block", (1.0, 0.0), 0.10)
    after = api.get_object_position("block")
    assert out.moved_m == pytest.approx(0.10, abs=0.015)
    assert math.hypot(after[0] - before[0] - 0.10, after[1] - before[1]) < 0.015
    assert abs(after[2] - before[2]) < 0.003 and abs(out.yaw_change) < 0.1  # it slid, not tipped or spun


def test_a_cube_turned_by_ninety_degrees(workshop):
    world, api = workshop
    world.reset()
    before = api.get_object_pose("cube_red")
    out = rm.turn_object(api, "cube_red", math.pi / 2)
    after = api.get_object_pose("cube_red")
    assert out.placed
    turned = (after["yaw"] - before["yaw"] + math.pi) % (2 * math.pi) - math.pi
    assert turned == pytest.approx(math.pi / 2, abs=0.1)
    assert math.dist(after["position"][:2], before["position"][:2]) < 0.01


def test_the_gripper_cannot_lift_the_wide_block(workshop):
    world, api = workshop
    world.reset()
    x, y, z = api.get_object_position("block")
    api.open_gripper(0.08)
    api.move_ee([x, y, 0.15])
    api.move_ee([x, y, z])  # the fingers (8 cm open) land on a 12 cm block's top
    api.close_gripper()
    api.move_ee([x, y, 0.2])
    assert api.get_object_position("block")[2] == pytest.approx(z, abs=0.005)


# --- through the sandbox -------------------------------------------------------------------------------------

SKILL = '''
SKILL_METADATA = {"name": "pull_out", "description": "pull a drawer out by its handle", "tags": ["drawer"]}

def run(robot, drawer="drawer", distance=0.1):
    pose = robot.get_handle_pose(drawer)
    x, y, z = pose["position"]
    d = pose["pull_direction"]
    robot.open_gripper(0.08)
    robot.move_ee([x, y, z + 0.1], yaw=pose["yaw"])
    robot.move_ee([x, y, z], yaw=pose["yaw"], pos_tolerance=0.003)
    if not robot.close_gripper():
        return False
    robot.move_ee_linear([x + d[0] * distance, y + d[1] * distance, z], max_force=60)
    robot.open_gripper(0.08)
    return robot.get_joint_state(drawer)["open_fraction"]
'''


def test_a_skill_in_the_sandbox_opens_the_drawer_with_the_new_methods_and_cannot_set_a_joint(workshop):
    from rvlab.config import SandboxSettings
    from rvlab.sandbox.runner import SandboxRunner
    from rvlab.sandbox.sources import MappingSkillSource
    from rvlab.sandbox.validation import FIXTURE_ROBOT_METHODS, validate_skill_source

    assert FIXTURE_ROBOT_METHODS == RobotAPI.FIXTURE_METHODS
    assert validate_skill_source(SKILL) == []
    world, _ = workshop
    world.reset()
    settings = SandboxSettings(wall_timeout_s=60.0, sim_budget_s=60.0, cpu_limit_s=20, memory_limit_mb=400,
                               step_budget=500_000, max_output_chars=5_000, max_call_depth=8)
    runner = SandboxRunner(world, settings, MappingSkillSource({}))
    try:
        result = runner.run(SKILL)
        assert result.ok, (result.error, result.logs)
        assert result.returned > 0.8 and result.post["articulated"]["drawer"]["open_fraction"] > 0.8
        assert result.pre["articulated"]["drawer"]["open_fraction"] < 0.05
        cheat = runner.run(SKILL.replace('return robot.get_joint_state(drawer)["open_fraction"]',
                                         'return robot.set_joint_state(drawer, 0.1)'))
        assert not cheat.ok and "set_joint_state" in str(cheat.error)
    finally:
        runner.close()


def test_scene_show_lists_the_workshop_joints(rvlab, tmp_path):
    import json

    code, out, _ = rvlab(tmp_path, "scene", "show", "workshop", "--json")
    assert code == 0
    joints = {f["joint"]["name"]: (f["joint"]["type"], f["joint"]["limits"]) for f in json.loads(out)["fixtures"]}
    assert joints == {"drawer": ("prismatic", [0.0, 0.1]), "chest_lid": ("revolute", [0.0, 1.9])}
    code, out, _ = rvlab(tmp_path, "scene", "show", "workshop")
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.strip()}
    assert rows["drawer"][1:3] == ["drawer", "drawer"] and "prismatic," in rows["drawer"]
    assert rows["chest"][1:3] == ["lid_box", "chest_lid"] and "revolute," in rows["chest"]


def test_the_fixture_api_text_names_every_fixture_method_and_no_other_scene_offers_them():
    from rvlab.sim.robot_api import FIXTURE_API_TEXT

    assert all(f"robot.{m}(" in FIXTURE_API_TEXT for m in RobotAPI.FIXTURE_METHODS)
    for scene in ("tabletop", "six_cubes", "cubes_and_cylinders"):
        with World(scene) as world:
            assert RobotAPI(world).METHODS == RobotAPI.METHODS


def test_fixture_calls_in_a_scene_without_fixtures_are_one_line_errors():
    with World("six_cubes") as world:
        api = RobotAPI(world)
        for call in (lambda: api.get_handle_pose("drawer"), lambda: api.get_joint_state("drawer")):
            with pytest.raises(RobotAPIError, match=r"unknown drawer or lidded box 'drawer'; they are \(none\)"):
                call()
        with pytest.raises(RobotAPIError, match="robot has no method 'move_ee_linear'"):
            api.call("move_ee_linear", [[0.4, 0.0, 0.2]])


def test_the_world_view_draws_the_drawer_where_its_joint_is(workshop):
    import copy

    from rvlab.sim.camera import SceneRenderer

    world, _ = workshop
    world.reset()
    closed = world.observation()
    opened = copy.deepcopy(closed)
    opened["articulated"]["drawer"]["joint_position"] = 0.1
    renderer = SceneRenderer(world.scene)
    try:
        a, b = renderer.render(closed, 96, 64), renderer.render(opened, 96, 64)
        assert a.shape == (64, 96, 3) and int((a != b).any(axis=2).sum()) > 20  # the tray drawn out
        assert (renderer.render(closed, 96, 64) == a).all()
    finally:
        renderer.close()


def test_a_restored_world_opens_the_drawer_the_same_way_twice(workshop):
    world, api = workshop
    world.reset()
    api.wait(600)  # long enough for everything at rest to fall asleep
    snap = world.snapshot()
    first = rm.open_drawer(api, "drawer").open_fraction
    world.restore(snap)
    second = rm.open_drawer(api, "drawer").open_fraction
    world.discard(snap)
    assert first > 0.8 and second == pytest.approx(first, abs=0.01)
