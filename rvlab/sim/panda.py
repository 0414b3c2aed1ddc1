"""The simulated Franka Panda in the physics world: arm tracking, the contact gripper, limit accounting.

The world owns stepping; the Panda only sets motor commands and reads state, so snapshot/restore and frame
listeners stay in one place (`World`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pybullet as pb

from rvlab.sim.kinematics import (ARM_JOINTS, EE_LINK, FINGER_JOINTS, Q_LOWER, Q_UPPER, QD_MAX, READY_Q,
                                  PandaKinematics, down_orientation)
from rvlab.sim.motion import CART_V, MotionLimits, Unreachable, check_reach, plan_line, yaw_of

ARM_FORCES = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
FINGER_SPEED = 0.08  # m/s per finger (the real hand: about 0.05-0.1 m/s)
GRASP_FORCE = 40.0  # N squeeze while holding
CONTACT_FORCE = 0.5  # N normal force that counts as touching
SQUEEZE_COS = 0.5  # a finger's contact squeezes when its normal is within 60 degrees of the closing axis
MAX_WIDTH = 0.08
_Q_LOW_TOL = [float(v) - 1e-3 for v in Q_LOWER]  # limit accounting tolerances, as plain floats
_Q_HIGH_TOL = [float(v) + 1e-3 for v in Q_UPPER]
_ZERO7 = [0.0] * 7
_ARM_KP, _ARM_KD = [0.6] * 7, [1.0] * 7  # arm position/velocity gains
_QD_TOL = [float(v) * 1.001 for v in QD_MAX]


@dataclass
class MoveOutcome:
    ok: bool
    error_m: float  # distance of the grasp point from the target at the end
    reason: str = ""
    sim_time_s: float = 0.0


@dataclass
class LinearOutcome:
    """How a guarded straight-line move ended: at the target, or stopped by force or by being blocked."""

    reached: bool
    stopped: str  # "reached", "force" (contact force over the limit) or "blocked" (the arm could not follow)
    contact: bool  # touched something other than what the fingers hold
    peak_force_n: float
    error_m: float
    sim_time_s: float = 0.0


BLOCKED_LAG_RAD = 0.08  # joint-space lag behind the plan that means the arm is held back (stalled against something)


@dataclass
class ControlState:
    """What the motors are commanded to do; saved with snapshots (pybullet's saveState does not keep it)."""

    arm_q: list[float] = field(default_factory=lambda: list(READY_Q))
    finger_target: float = MAX_WIDTH / 2  # per finger
    finger_force: float = 40.0
    limit_violations: int = 0


class Panda:
    def __init__(self, client: int, base_position: tuple[float, float, float], dt: float,
                 step: Callable[[int], None], speed: float = 1.0) -> None:
        self.client = client
        self.dt = dt
        self._step = step
        self.base = np.array(base_position, dtype=float)
        self.limits = MotionLimits(speed)
        self.kin = PandaKinematics(base_position)
        self.body = pb.loadURDF("franka_panda/panda.urdf", list(base_position), useFixedBase=True,
                                flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        gear = pb.createConstraint(self.body, FINGER_JOINTS[0], self.body, FINGER_JOINTS[1], pb.JOINT_GEAR,
                                   [1, 0, 0], [0, 0, 0], [0, 0, 0], physicsClientId=client)
        pb.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50, physicsClientId=client)
        for finger in FINGER_JOINTS:
            pb.changeDynamics(self.body, finger, lateralFriction=1.2, spinningFriction=0.002,
                              frictionAnchor=True, physicsClientId=client)
        self.control = ControlState()
        self.reset()

    # --- state -------------------------------------------------------------------------------------------

    def reset(self) -> None:
        for j, q in zip(ARM_JOINTS, READY_Q):
            pb.resetJointState(self.body, j, float(q), 0.0, physicsClientId=self.client)
        for f in FINGER_JOINTS:
            pb.resetJointState(self.body, f, MAX_WIDTH / 2, 0.0, physicsClientId=self.client)
        self.control = ControlState()
        self.apply_control()

    def q(self) -> np.ndarray:
        states = pb.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def qd(self) -> np.ndarray:
        states = pb.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        state = pb.getLinkState(self.body, EE_LINK, computeForwardKinematics=True, physicsClientId=self.client)
        return np.array(state[4]), np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)

    def gripper_width(self) -> float:
        states = pb.getJointStates(self.body, FINGER_JOINTS, physicsClientId=self.client)
        return float(states[0][0] + states[1][0])

    def closing_axis(self) -> tuple[float, float, float]:
        """The fingers' line of travel in the world (the hand's y axis): a squeeze pushes along it."""
        _, rot = self.ee_pose()
        return float(rot[0, 1]), float(rot[1, 1]), float(rot[2, 1])

    def finger_contacts(self) -> tuple[set[int], set[int]]:
        """Bodies each finger presses on from the side, with at least CONTACT_FORCE newtons.

        A contact counts only when its normal lies within 60 degrees of the fingers' line of travel
        (SQUEEZE_COS): fingertips resting on top of an object too wide to straddle press on it along the
        vertical, and counted, `close_gripper` reported that object held (and the observation's `holding`
        named it) while the fingers closed on nothing but its top face."""
        ax, ay, az = self.closing_axis()
        found: list[set[int]] = []
        for finger in FINGER_JOINTS:
            bodies = set()
            for c in pb.getContactPoints(bodyA=self.body, linkIndexA=finger, physicsClientId=self.client):
                if c[2] != self.body and c[9] >= CONTACT_FORCE and \
                        abs(c[7][0] * ax + c[7][1] * ay + c[7][2] * az) >= SQUEEZE_COS:
                    bodies.add(c[2])
            found.append(bodies)
        return found[0], found[1]

    def held_body(self) -> int | None:
        left, right = self.finger_contacts()
        both = left & right
        return min(both) if both else None

    # --- control -----------------------------------------------------------------------------------------

    def apply_control(self, qd: np.ndarray | None = None) -> None:
        self.apply_arm(qd)
        self.apply_fingers()

    def apply_arm(self, qd: np.ndarray | None = None) -> None:
        pb.setJointMotorControlArray(
            self.body, ARM_JOINTS, pb.POSITION_CONTROL, targetPositions=self.control.arm_q,
            targetVelocities=list(qd) if qd is not None else _ZERO7, forces=ARM_FORCES,
            positionGains=_ARM_KP, velocityGains=_ARM_KD, physicsClientId=self.client)

    def apply_fingers(self) -> None:
        c = self.control
        pb.setJointMotorControlArray(
            self.body, list(FINGER_JOINTS), pb.POSITION_CONTROL, targetPositions=[c.finger_target] * 2,
            forces=[c.finger_force] * 2, positionGains=[0.2] * 2, physicsClientId=self.client)

    def _account_limits(self) -> None:
        """Count a step in which any arm joint is outside its position limits or over its velocity limit.

        Runs after every physics step of a motion, so it compares plain floats (numpy costs more than the
        comparisons on seven values)."""
        states = pb.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.client)
        for (q, qd, *_), low, high, vmax in zip(states, _Q_LOW_TOL, _Q_HIGH_TOL, _QD_TOL):
            if q < low or q > high or abs(qd) > vmax:
                self.control.limit_violations += 1
                return

    def move_ee(self, target: np.ndarray, yaw: float | None, tolerance: float, timeout_s: float) -> MoveOutcome:
        """Straight line to `target` with the gripper down; honours `timeout_s` of simulated time."""
        check_reach(target, self.base)
        q0 = np.array(self.control.arm_q)  # plan from the commanded pose: tracking error does not accumulate
        start, rot = self.kin.forward(q0)
        yaw_start = yaw_of(rot)
        yaw_target = yaw_start if yaw is None else yaw
        path = plan_line(self.kin, q0, start, target, yaw_start, yaw_target, self.limits, self.dt)
        elapsed = 0.0
        q_rows, qd_rows = path.q.tolist(), path.qd.tolist()  # plain lists: pybullet converts them faster
        for k in range(len(q_rows)):
            if elapsed >= timeout_s:
                self._hold_here()
                err = float(np.linalg.norm(self.ee_pose()[0] - target))
                return MoveOutcome(False, err, f"timeout_s={timeout_s} s expired before the target was reached",
                                   elapsed)
            self.control.arm_q = q_rows[k]
            self.apply_arm(qd_rows[k])
            self._step(1)
            self._account_limits()
            elapsed += self.dt
        self.apply_control()
        err = float(np.linalg.norm(self.ee_pose()[0] - target))
        settle = 0
        while settle < 120 and elapsed < timeout_s and (err > 2e-4 or np.max(np.abs(self.qd())) > 0.02):
            self._step(1)
            self._account_limits()
            elapsed += self.dt
            settle += 1
            err = float(np.linalg.norm(self.ee_pose()[0] - target))
        ok = err <= tolerance
        reason = "" if ok else f"ended {err * 1000:.1f} mm from the target (pos_tolerance {tolerance * 1000:.1f} mm)"
        return MoveOutcome(ok, err, reason, elapsed)

    def contact_force(self, ignore: int | None) -> float:
        """Total normal force on the arm and hand from every body except `ignore` (what the fingers hold)."""
        total = 0.0
        for c in pb.getContactPoints(bodyA=self.body, physicsClientId=self.client):
            if c[2] != self.body and c[2] != ignore:
                total += c[9]
        return total

    def move_linear(self, target: np.ndarray, yaw: float | None, max_force: float, timeout_s: float,
                    max_speed: float) -> LinearOutcome:
        """A straight line to `target` at no more than `max_speed` m/s that stops where it is when the contact
        force passes `max_force` or the arm is held back; what the fingers held at the start (a handle) does
        not count as contact. Slow, because a push at the free motion's speed strikes with an impulse of tens
        of newtons before anything slides."""
        check_reach(target, self.base)
        q0 = np.array(self.control.arm_q)
        start, rot = self.kin.forward(q0)
        yaw_start = yaw_of(rot)
        limits = self.limits.slowed(min(1.0, max_speed / (CART_V * self.limits.speed)))
        path = plan_line(self.kin, q0, start, target, yaw_start, yaw_start if yaw is None else yaw, limits,
                         self.dt)
        held = self.held_body()
        elapsed, peak, touched = 0.0, 0.0, False
        stopped = ""
        for q_row, qd_row in zip(path.q.tolist(), path.qd.tolist()):
            if elapsed >= timeout_s:
                stopped = "timeout"
                break
            self.control.arm_q = q_row
            self.apply_arm(qd_row)
            self._step(1)
            self._account_limits()
            elapsed += self.dt
            force = self.contact_force(held)
            touched = touched or force >= CONTACT_FORCE
            peak = max(peak, force)
            if force > max_force:
                stopped = "force"
                break
            if float(np.max(np.abs(self.q() - np.array(q_row)))) > BLOCKED_LAG_RAD:
                stopped = "blocked"
                break
        if stopped:
            self._hold_here()
            self._step(12)
            elapsed += 12 * self.dt
        else:
            self.apply_control()
            for _ in range(60):
                self._step(1)
                elapsed += self.dt
                if float(np.max(np.abs(self.qd()))) < 0.02:
                    break
        err = float(np.linalg.norm(self.ee_pose()[0] - target))
        reached = not stopped and err <= 0.005
        return LinearOutcome(reached, stopped or ("reached" if reached else "blocked"), touched, round(peak, 2),
                             err, elapsed)

    def _hold_here(self) -> None:
        self.control.arm_q = list(self.q())
        self.apply_control()

    def plan_only(self, target: np.ndarray, yaw: float | None = None):
        """Plan without moving (used by tests and the benchmark to inspect trajectories)."""
        check_reach(target, self.base)
        q0 = np.array(self.control.arm_q)
        start, rot = self.kin.forward(q0)
        yaw_start = yaw_of(rot)
        return plan_line(self.kin, q0, start, target, yaw_start,
                         yaw_start if yaw is None else yaw, self.limits, self.dt)

    def move_fingers(self, width: float, steps: int, force: float = 40.0) -> None:
        """Open (or set) the fingers to `width` at the hand's finger speed, running at least `steps` steps."""
        goal = max(0.0, min(MAX_WIDTH, width)) / 2
        per_step = FINGER_SPEED * self.dt
        if self.held_body() is not None and goal * 2 > self.gripper_width():
            # Release gently: stop squeezing first, so the fingers do not flick the object sideways as they part.
            self.control.finger_target = self.gripper_width() / 2
            self.control.finger_force = 5.0
            self.apply_control()
            self._step(12)
        self.control.finger_force = force
        current = max(self.control.finger_target, self.gripper_width() / 2) if goal * 2 > self.gripper_width() \
            else self.control.finger_target
        needed = math.ceil(abs(goal - current) / per_step) + 20
        for _ in range(max(steps, needed)):
            current += max(-per_step, min(per_step, goal - current))
            self.control.finger_target = current
            self.apply_fingers()
            self._step(1)

    def close_until_contact(self, steps: int) -> bool:
        """Close at finger speed until both fingers press on something; then squeeze and report a hold."""
        per_step = FINGER_SPEED * self.dt
        self.control.finger_force = GRASP_FORCE
        for _ in range(max(steps, 1)):
            left, right = self.finger_contacts()
            if left and right:
                break
            if self.control.finger_target <= 0.0 and self.gripper_width() < 0.001:
                break
            self.control.finger_target = max(0.0, self.control.finger_target - per_step)
            self.apply_fingers()
            self._step(1)
        left, right = self.finger_contacts()
        if left & right:
            # Squeeze: aim a little inside the surface so the position motor presses with up to GRASP_FORCE.
            self.control.finger_target = max(0.0, self.gripper_width() / 2 - 0.004)
            self.apply_control()
            self._step(24)
            return self.held_body() is not None
        return False

    def grasp_frame(self) -> np.ndarray:
        return down_orientation(yaw_of(self.ee_pose()[1]))

    def close(self) -> None:
        self.kin.close()


__all__ = ["Panda", "MoveOutcome", "LinearOutcome", "Unreachable", "ControlState"]
