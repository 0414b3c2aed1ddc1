"""The physics world: observation shape, snapshot/restore exactness, reset."""

import numpy as np
import pybullet as pb
import pytest

from rvlab.sim.kinematics import EE_LINK, PandaKinematics, Q_LOWER, Q_UPPER
from rvlab.sim.manipulation import pick_and_place
from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.world import World


@pytest.fixture(scope="module")
def world():
    w = World("tabletop")
    yield w
    w.close()


def test_observation_shape(world):
    world.reset()
    obs = world.observation()
    assert set(obs) >= {"ee_position", "gripper_width", "joint_positions", "objects", "box", "holding"}
    assert len(obs["joint_positions"]) == 7
    cube = obs["objects"]["cube_red"]
    assert cube["size"] == [0.05, 0.05, 0.05] and cube["color"] == "red"
    assert cube["position"][2] == pytest.approx(0.025, abs=0.001)
    assert obs["box"]["size"] == [0.13, 0.13, 0.06]
    assert world.all_names[-1] == "box" and "box" not in obs["objects"]


def test_snapshot_restore_is_bit_for_bit(world):
    world.reset()
    api = RobotAPI(world)
    api.move_ee([0.5, 0.1, 0.2])
    snap = world.snapshot()
    before = world.exact_state()
    obs_before = world.observation()
    pick_and_place(api, "cube_green", (0.4, 0.2))
    assert world.exact_state() != before
    world.restore(snap)
    assert world.exact_state() == before
    assert world.observation() == obs_before
    # and the world evolves identically from the restored state
    world.step(50)
    after_a = world.exact_state()
    world.restore(snap)
    world.step(50)
    assert world.exact_state() == after_a
    world.discard(snap)


def test_reset_returns_to_initial_layout(world):
    world.reset()
    initial = world.observation()
    pick_and_place(RobotAPI(world), "cube_blue", (0.4, 0.15))
    world.reset()
    assert world.observation() == initial


def test_relayout_applies_seeded_positions(world):
    world.relayout(5)
    obs = world.observation()["objects"]
    from rvlab.sim.scene import load_scene
    spec = load_scene("tabletop", 5)
    for o in spec.objects:
        assert obs[o.name]["position"][:2] == pytest.approx(list(o.position), abs=0.002)
    world.relayout(None)


def test_analytic_kinematics_matches_the_physics_robot(world):
    kin = PandaKinematics()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(Q_LOWER, Q_UPPER)
        for j, v in enumerate(q):
            pb.resetJointState(world.panda.body, j, float(v), physicsClientId=world.client)
        state = pb.getLinkState(world.panda.body, EE_LINK, computeForwardKinematics=True, physicsClientId=world.client)
        pos, _ = kin.forward(q)
        assert np.allclose(pos, state[4], atol=1e-6)
    world.reset()
