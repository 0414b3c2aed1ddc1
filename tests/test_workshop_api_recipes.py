"""The fixture API text is enough to write each primitive: skills written from its lines alone (the handle grasp,
a drawer pulled or pushed along `pull_direction`, a lid carried round its hinge, a wide object pushed with the
fingers 4 cm apart, a cube turned by the seed pick-and-place's target_yaw) run in the real sandbox on the
workshop and pass the ladder rung's checks, the close rungs from their start brought about by the arm.

Why a test: a small model copies what the prompt says, so a recipe there that does not work in physics (the
fingers open 8 cm striking the cube beside the block, a lid carried straight up slipping out of the grasp, both
seen) fails every attempt however well it is followed. Each skill reads every figure at run time (no coordinate
of this layout in it) and takes the rung's own values as run() defaults, as the planner asks.
"""

from __future__ import annotations

import math

import pytest

from rvlab.agents import ladder
from rvlab.agents.ladder_fixtures import lid_carry
from rvlab.config import SandboxSettings
from rvlab.goals import vocabulary as ck
from rvlab.sandbox.runner import SandboxRunner
from rvlab.sandbox.sources import DirectorySkillSource, seed_skills_dir
from rvlab.sim.robot_api import FIXTURE_API_TEXT
from rvlab.sim.start_state import bring_about
from rvlab.sim.world import World

HEAD = 'SKILL_METADATA = {{"name": "{name}", "description": "{name}", "tags": []}}\n\n'

GRASP = '''
def grasp(robot, fixture, above=0.0):
    pose = robot.get_handle_pose(fixture)
    x, y, z = pose["position"]
    robot.open_gripper(0.08)
    robot.move_ee([x, y, z + 0.1], yaw=pose["yaw"])
    robot.move_ee([x, y, z + above], yaw=pose["yaw"], pos_tolerance=0.003)
    return robot.close_gripper()


def let_go(robot):
    robot.open_gripper(0.08)
    ee = robot.get_ee_position()
    robot.move_ee([ee[0], ee[1], ee[2] + 0.08])
'''

DRAWER = GRASP + '''
def run(robot, drawer="drawer", distance={distance}):
    if not grasp(robot, drawer):
        return False
    pose = robot.get_handle_pose(drawer)
    x, y, z = pose["position"]
    d = pose["pull_direction"]
    robot.move_ee_linear([x + distance * d[0], y + distance * d[1], z], yaw=pose["yaw"])
    let_go(robot)
    return True
'''

CLOSE_DRAWER = DRAWER.replace("def run(robot, drawer=\"drawer\", distance={distance}):",
                              "def run(robot, drawer=\"drawer\"):\n    distance = -robot.get_joint_state(drawer)"
                              "[\"position\"]")

LID = GRASP + '''
def run(robot, box="chest", degrees={degrees}):
    if not grasp(robot, box, above=0.015):
        return False
    pose = robot.get_handle_pose(box)
    hinge, u = pose["hinge"], pose["pull_direction"]
    g = robot.get_ee_position()
    s = (g[0] - hinge[0]) * u[0] + (g[1] - hinge[1]) * u[1]
    r = math.hypot(s, g[2] - hinge[2])
    a0 = math.atan2(g[2] - hinge[2], s)
    steps = max(1, math.ceil(abs(degrees) / 10))
    for k in range(1, steps + 1):
        a = a0 + math.radians(degrees) * k / steps
        robot.move_ee_linear([hinge[0] + r * math.cos(a) * u[0], hinge[1] + r * math.cos(a) * u[1],
                              hinge[2] + r * math.sin(a)], yaw=pose["yaw"], speed=0.2, max_force=80)
    let_go(robot)
    robot.wait(120)
    return True
'''

CLOSE_LID = LID.replace("def run(robot, box=\"chest\", degrees={degrees}):",
                        "def run(robot, box=\"chest\"):\n    degrees = -math.degrees(robot.get_joint_state(box)"
                        "[\"position\"]) - 5")

PUSH = '''
def run(robot, obj="block", target_xy={target}):
    o = robot.get_observation()["objects"][obj]
    x, y, _ = o["position"]
    sx, sy, sz = o["size"]
    distance = math.hypot(target_xy[0] - x, target_xy[1] - y)
    dx, dy = (target_xy[0] - x) / distance, (target_xy[1] - y) / distance
    yaw = math.atan2(dy, dx)
    while yaw > math.pi / 2:
        yaw -= math.pi
    while yaw < -math.pi / 2:
        yaw += math.pi
    back = abs(dx) * sx / 2 + abs(dy) * sy / 2 + 0.04
    h = min(sz / 2, 0.03)
    px, py = x - back * dx, y - back * dy
    robot.open_gripper(0.04)
    robot.move_ee([px, py, sz + 0.08], yaw=yaw)
    robot.move_ee([px, py, h], yaw=yaw)
    robot.move_ee_linear([px + (distance + 0.03) * dx, py + (distance + 0.03) * dy, h], max_force=40, yaw=yaw)
    ee = robot.get_ee_position()
    robot.move_ee([ee[0] - 0.02 * dx, ee[1] - 0.02 * dy, h])
    robot.move_ee([ee[0] - 0.02 * dx, ee[1] - 0.02 * dy, sz + 0.08])
    return True
'''

TURN = '''
def run(robot, cube_name="cube_red", angle=1.5708):
    pose = robot.get_object_pose(cube_name)
    x, y, _ = pose["position"]
    return skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=[x, y],
                       target_yaw=pose["yaw"] + angle)
'''


def _skill(rung: str, obs) -> str:
    proposal = ladder.task_named(rung).build(obs)
    checks = proposal["checks"]
    if rung == "open_drawer":
        f = obs["articulated"][checks[0]["obj"]]
        body = DRAWER.format(distance=f["limits"][1] - f["joint_position"])
    elif rung == "close_drawer":
        body = CLOSE_DRAWER
    elif rung == "open_lid":
        # the angle the rung's description says (rvlab.agents.ladder_fixtures), in whole degrees as it words it
        body = LID.format(degrees=round(math.degrees(lid_carry(obs["articulated"][checks[0]["obj"]]))))
    elif rung == "close_lid":
        body = CLOSE_LID
    elif rung == "push_block":
        body = PUSH.format(target=checks[0]["xy"])
    else:
        body = TURN
    return HEAD.format(name=rung) + "import math\n" + body


@pytest.fixture(scope="module")
def workshop():
    with World("workshop") as world:
        runner = SandboxRunner(world, SandboxSettings(), DirectorySkillSource(seed_skills_dir()))
        yield world, runner
        runner.close()


def test_the_api_text_has_each_recipe_a_skill_below_follows():
    for words in ("grasp a handle", "pull_direction pushes it in", "moves on a circle about the hinge",
                  "move_ee_linear(..., speed=0.2, max_force=80) per 10 degrees",
                  "open_gripper(0.04)", "add or subtract math.pi"):
        assert words in FIXTURE_API_TEXT


@pytest.mark.parametrize("rung", ["open_drawer", "close_drawer", "open_lid", "close_lid", "push_block",
                                  "turn_cube"])
def test_a_skill_written_from_the_api_text_passes_the_rung(workshop, rung):
    world, runner = workshop
    world.clear_start()
    world.reset()
    proposal = ladder.task_named(rung).build(world.observation())
    assert proposal is not None
    if proposal.get("start"):
        bring_about(world, proposal["start"])
    world.reset()
    result = runner.run(_skill(rung, world.observation()), {}, rung)
    assert result.ok and result.returned is True, (result.error, result.logs[-3:])
    checks, problems = ck.validate_checks(proposal["checks"], list(result.pre["objects"]) +
                                          list(result.pre["articulated"]))
    assert problems == []
    failed = [r.detail for r in ck.evaluate_all(checks, result.pre, result.post) if not r.passed]
    assert failed == []
    world.clear_start()
