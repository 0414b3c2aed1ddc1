"""A grasp is a squeeze from the sides: fingertips pressed on top of an object too wide to straddle hold nothing.

Before, `close_gripper` counted any contact on both fingers, so the fingers resting on the workshop block's top
(the seed pick-and-place called on it goes down to its centre) made it report the block held and the
observation's `holding` name it, and a skill went on to "carry" a block that never left the table. Real physics
throughout: the arm is driven down onto the block through the robot API.
"""

from __future__ import annotations

import pytest

from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.world import World


@pytest.fixture(scope="module")
def workshop():
    with World("workshop") as world:
        yield world, RobotAPI(world)


def _down_on(api: RobotAPI, name: str) -> list[float]:
    x, y, z = api.get_object_position(name)
    api.open_gripper(0.08)
    assert api.move_ee([x, y, z + 0.12], pos_tolerance=0.003)
    api.move_ee([x, y, z], pos_tolerance=0.003)  # the block stops the fingertips on its top
    return [x, y, z]


def test_fingertips_on_top_of_the_wide_block_hold_nothing(workshop):
    world, api = workshop
    world.reset()
    x, y, z = _down_on(api, "block")
    tips = world.panda.ee_pose()[0][2]
    assert tips > z + 0.015  # the fingers stand on the block's top face, not around it
    assert api.close_gripper() is False
    assert world.observation()["holding"] is None
    api.move_ee([x, y, z + 0.15], pos_tolerance=0.01)
    assert api.get_object_position("block")[2] == pytest.approx(z, abs=0.002)  # it never left the table


def test_a_cube_squeezed_from_the_sides_is_still_held_and_lifted(workshop):
    world, api = workshop
    world.reset()
    x, y, z = _down_on(api, "cube_red")
    assert api.close_gripper() is True
    assert world.observation()["holding"] == "cube_red"
    api.move_ee([x, y, z + 0.1], pos_tolerance=0.003)
    assert api.get_object_position("cube_red")[2] > z + 0.08
