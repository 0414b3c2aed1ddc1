"""IK accuracy, ruckig limits along trajectories, straight lines, grasp/hold/release."""

import math

import numpy as np
import pytest

from rvlab.sim.kinematics import QD_MAX, READY_Q, PandaKinematics, down_orientation
from rvlab.sim.motion import CART_A, CART_J, CART_V, MotionLimits, Unreachable, plan_line
from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.world import DT, World


@pytest.fixture(scope="module")
def world():
    w = World("tabletop")
    yield w
    w.close()


def test_ik_is_submillimetre_across_the_workspace():
    kin = PandaKinematics()
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(60):
        target = np.array([rng.uniform(0.3, 0.7), rng.uniform(-0.4, 0.4), rng.uniform(0.02, 0.35)])
        res = kin.solve(target, down_orientation(rng.uniform(-0.7, 0.7)), READY_Q)
        errors.append(res.position_error)
        assert res.ok
    assert max(errors) < 1e-4  # 0.1 mm


def test_trajectory_respects_limits_and_stays_on_the_line():
    kin = PandaKinematics()
    start, _ = kin.forward(READY_Q)
    target = np.array([0.45, -0.3, 0.05])
    limits = MotionLimits(1.0)
    path = plan_line(kin, READY_Q, start, target, 0.0, 0.4, limits, DT)
    assert np.all(np.abs(path.qd) <= QD_MAX * 0.96)
    assert path.profile_peak["velocity"] <= CART_V + 1e-9
    assert path.profile_peak["acceleration"] <= CART_A + 1e-9
    assert path.profile_peak["jerk"] <= CART_J + 1e-9
    direction = (target - start) / np.linalg.norm(target - start)
    deviations = []
    for q in path.q[::3]:
        p, _ = kin.forward(q)
        rel = p - start
        deviations.append(np.linalg.norm(rel - direction * rel.dot(direction)))
    assert max(deviations) < 1e-3
    end, _ = kin.forward(path.q[-1])
    assert np.linalg.norm(end - target) < 5e-5


def test_speed_factor_slows_the_motion():
    kin = PandaKinematics()
    start, _ = kin.forward(READY_Q)
    target = np.array([0.6, 0.2, 0.1])
    fast = plan_line(kin, READY_Q, start, target, 0.0, 0.0, MotionLimits(1.0), DT)
    slow = plan_line(kin, READY_Q, start, target, 0.0, 0.0, MotionLimits(0.25), DT)
    assert slow.duration_s > 1.5 * fast.duration_s


def test_move_ee_reaches_target_accurately(world):
    world.reset()
    api = RobotAPI(world)
    for target in ([0.5, 0.0, 0.3], [0.35, -0.3, 0.1], [0.65, 0.3, 0.05]):
        assert api.move_ee(target, pos_tolerance=0.001)
        assert np.linalg.norm(np.array(api.get_ee_position()) - target) < 0.001
    assert world.panda.control.limit_violations == 0


def test_unreachable_target_fails_fast_with_reason(world):
    world.reset()
    api = RobotAPI(world)
    t0 = world.sim_time
    assert api.move_ee([1.5, 0.0, 0.2]) is False
    assert world.sim_time == t0  # nothing moved
    assert "unreachable" in api.logs[-1] and "reaches" in api.logs[-1]
    assert api.move_ee([0.5, 0.0, -0.05]) is False
    assert "below the table" in api.logs[-1]
    with pytest.raises(Unreachable):
        world.panda.plan_only(np.array([0.05, 0.0, 0.3]))


def test_timeout_is_simulated_time(world):
    world.reset()
    api = RobotAPI(world)
    api.begin_attempt()
    assert api.move_ee([0.35, 0.35, 0.05], timeout_s=0.1) is False
    assert api.sim_time_s == pytest.approx(0.1, abs=2 * DT)
    assert "timeout_s=0.1" in api.logs[-1]


def test_grasp_hold_and_release(world):
    world.reset()
    api = RobotAPI(world)
    pos = api.get_object_position("cube_red")
    api.open_gripper(0.08)
    api.move_ee([pos[0], pos[1], 0.15], yaw=0.0)
    api.move_ee(pos)
    assert api.close_gripper() is True
    # it stops at the surface: width is the cube's size, not closed
    assert api.get_gripper_width() == pytest.approx(0.05, abs=0.004)
    api.move_ee([pos[0], pos[1], 0.2])
    assert world.observation()["holding"] == "cube_red"
    assert api.get_object_position("cube_red")[2] > 0.15
    api.move_ee([0.5, 0.1, 0.2])
    held = api.get_object_position("cube_red")
    ee = api.get_ee_position()
    assert math.dist(held, ee) < 0.004  # no drift in transit beyond a few mm
    api.move_ee([0.5, 0.1, 0.027])
    api.open_gripper(0.08)
    api.move_ee([0.5, 0.1, 0.15])
    assert world.observation()["holding"] is None
    final = api.get_object_position("cube_red")
    assert final[2] == pytest.approx(0.025, abs=0.002)
    assert math.dist(final[:2], [0.5, 0.1]) < 0.006


def test_close_on_nothing_reports_not_held(world):
    world.reset()
    api = RobotAPI(world)
    api.move_ee([0.5, 0.0, 0.2])
    assert api.close_gripper() is False
    assert api.get_gripper_width() < 0.002
