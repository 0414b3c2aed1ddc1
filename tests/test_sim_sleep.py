"""Resting objects sleep (pybullet skips them) and must still behave: wake on contact, fall when their support
goes, and come back from a snapshot awake and in the right place."""

import math

import pybullet as pb
import pytest

from rvlab.sim.manipulation import pick_and_place
from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.world import World


@pytest.fixture()
def world():
    w = World("tabletop")
    yield w
    w.close()


def _asleep(world: World, name: str) -> bool:
    """Bullet clears a sleeping body's velocities to exactly zero; an awake one jitters even at rest."""
    lin, ang = pb.getBaseVelocity(world.bodies[name], physicsClientId=world.client)
    return not any(lin) and not any(ang)


def _z(world: World, name: str) -> float:
    return pb.getBasePositionAndOrientation(world.bodies[name], physicsClientId=world.client)[0][2]


def test_a_new_layout_sleeps_and_a_sleeping_cube_can_be_picked_and_placed(world):
    world.step(5)
    assert all(_asleep(world, n) for n in world.object_names)
    outcome = pick_and_place(RobotAPI(world), "cube_red", (0.35, 0.15))
    assert outcome.placed and outcome.place_error_m < 0.005
    assert not _asleep(world, "cube_red")  # just placed: awake until it has rested for 2 s
    world.step(600)
    assert _asleep(world, "cube_red")


def test_a_sleeping_cube_falls_when_the_cube_under_it_is_pushed_away(world):
    api = RobotAPI(world)
    blue = api.get_object_position("cube_blue")
    assert pick_and_place(api, "cube_green", (blue[0], blue[1]), target_z=0.075).placed
    world.step(720)
    assert _asleep(world, "cube_green") and _asleep(world, "cube_blue")
    # Sweep the closed fingers through the bottom cube, below the top one.
    api.close_gripper()
    api.move_ee([blue[0], blue[1] - 0.1, 0.1])
    api.move_ee([blue[0], blue[1] - 0.1, 0.015])
    api.move_ee([blue[0], blue[1] + 0.08, 0.015])
    world.step(240)
    assert math.dist(api.get_object_position("cube_blue")[:2], blue[:2]) > 0.05
    assert _z(world, "cube_green") == pytest.approx(0.025, abs=0.003)  # on the table, not floating


def test_a_cube_restored_in_mid_air_falls_again(world):
    red = world.bodies["cube_red"]
    pos = pb.getBasePositionAndOrientation(red, physicsClientId=world.client)[0]
    world.step(1)
    pb.changeDynamics(red, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=world.client)
    pb.resetBasePositionAndOrientation(red, [pos[0], pos[1], 0.2], [0, 0, 0, 1], physicsClientId=world.client)
    world.step(2)
    pb.changeDynamics(red, -1, activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING, physicsClientId=world.client)
    snap = world.snapshot()
    falling_from = _z(world, "cube_red")
    world.step(900)
    assert _asleep(world, "cube_red") and _z(world, "cube_red") == pytest.approx(0.025, abs=0.001)
    world.restore(snap)
    assert _z(world, "cube_red") == falling_from
    world.step(240)
    assert _z(world, "cube_red") == pytest.approx(0.025, abs=0.001)


def test_a_cube_moved_while_asleep_is_grasped_where_the_snapshot_put_it(world):
    """A sleeping collider's bounding box is not updated by pybullet's restore; without the rebuild the fingers
    would close through the restored cube."""
    api = RobotAPI(world)
    snap = world.snapshot()
    assert pick_and_place(api, "cube_green", (0.36, 0.15)).placed
    world.step(900)  # asleep at the new place
    world.restore(snap)
    assert pick_and_place(api, "cube_green", (0.62, -0.2)).placed


def test_after_a_restore_the_same_skill_gives_the_same_result_whatever_ran_before(world):
    """Bit-for-bit before sleeping existed; now within a few tens of micrometres (26 um seen): Bullet keeps some
    sleep-related history a restore cannot reset (see World.restore). The undo between attempts must still
    give every attempt the same world to a precision far below what any check can see (millimetres)."""
    api = RobotAPI(world)
    assert pick_and_place(api, "cube_yellow", (0.62, -0.15)).placed
    snap = world.snapshot()
    histories = [
        lambda: None,
        lambda: world.step(2000),  # everything falls asleep
        lambda: pick_and_place(api, "cube_blue", (0.35, 0.2)),
        lambda: (pick_and_place(api, "cube_red", (0.45, 0.0), target_z=0.075), world.step(900)),  # a stack sleeps
    ]
    errors, states = [], []
    for history in histories:
        world.restore(snap)
        history()
        world.restore(snap)
        outcome = pick_and_place(api, "cube_green", (0.36, 0.15))
        assert outcome.placed
        errors.append(outcome.place_error_m)
        states.append(world.observation()["objects"])
    assert max(errors) - min(errors) < 1e-4  # 0.1 mm
    for objects in states[1:]:
        for name, obj in objects.items():
            assert math.dist(obj["position"], states[0][name]["position"]) < 1e-4
    world.discard(snap)
