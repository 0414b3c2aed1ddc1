"""Straight-line Cartesian motion: a ruckig jerk-limited profile along the line, turned into joint waypoints
by accurate IK, and checked against the Franka joint velocity and acceleration limits.

Planning happens entirely before the arm moves, so an unreachable target (or an unreachable point on the way)
fails fast with a reason instead of the arm flailing halfway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ruckig

from rvlab.sim.kinematics import QD_MAX, QDD_MAX, QDDD_MAX, READY_Q, PandaKinematics, down_orientation

# Franka Cartesian limits (translation), scaled by the speed factor.
CART_V, CART_A, CART_J = 1.7, 13.0, 6500.0
# Rotation about z: the wrist limits, conservatively.
ROT_V, ROT_A, ROT_J = 2.5, 12.5, 5000.0
WAYPOINT_EVERY = 8  # physics steps between IK waypoints (30 Hz at 240 Hz physics)
REACH_RADIUS = 0.855  # from the shoulder (0, 0, 0.333); the Panda's nominal reach
MIN_Z = 0.0  # the grasp point may not go below the table top


class Unreachable(Exception):
    """The target, or a point on the straight line to it, cannot be reached with the gripper pointing down."""


@dataclass(frozen=True)
class MotionLimits:
    """`speed` scales every limit linearly (the user's knob); `time_scale` < 1 slows one path down uniformly
    in time (velocity x s, acceleration x s^2, jerk x s^3) when its joint motion would exceed the limits."""

    speed: float = 1.0
    time_scale: float = 1.0

    def slowed(self, factor: float) -> "MotionLimits":
        return MotionLimits(self.speed, self.time_scale * factor)

    @property
    def joint_velocity(self) -> np.ndarray:
        return QD_MAX * self.speed

    @property
    def joint_acceleration(self) -> np.ndarray:
        return QDD_MAX * self.speed

    @property
    def joint_jerk(self) -> np.ndarray:
        return QDDD_MAX * self.speed


@dataclass
class JointPath:
    """Joint targets at every physics step (positions and velocities) plus the planned Cartesian profile."""

    q: np.ndarray  # (n, 7)
    qd: np.ndarray  # (n, 7)
    duration_s: float
    profile_peak: dict[str, float]  # peak |v|, |a|, |j| of the path parameter (m/s, m/s^2, m/s^3)
    limits: MotionLimits


def yaw_of(rot: np.ndarray) -> float:
    """Gripper yaw (rotation of the finger axis about world z) for a downward-pointing grasp frame."""
    return math.atan2(rot[1, 0], rot[0, 0])


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def check_reach(target: np.ndarray, base: np.ndarray) -> None:
    rel = target - base
    if target[2] < MIN_Z - 1e-9:
        raise Unreachable(f"z = {target[2]:.3f} m is below the table top (z must be >= {MIN_Z})")
    dist = math.dist(rel, (0.0, 0.0, 0.333))
    if dist > REACH_RADIUS:
        raise Unreachable(f"[{target[0]:.3f}, {target[1]:.3f}, {target[2]:.3f}] is {dist:.2f} m from the shoulder; "
                          f"the arm reaches {REACH_RADIUS} m (workspace x 0.3..0.7, y -0.4..0.4 is safe)")
    if math.hypot(rel[0], rel[1]) < 0.2:
        raise Unreachable(f"[{target[0]:.3f}, {target[1]:.3f}, {target[2]:.3f}] is too close to the robot base "
                          "(keep x*x + y*y >= 0.2**2)")


def _profile(distance: float, dyaw: float, limits: MotionLimits, dt: float,
             every: int = 1) -> tuple[np.ndarray, np.ndarray, dict]:
    """Jerk-limited profile of a path parameter u in [0, 1] sampled every `dt`; returns (u, du/dt, peaks).

    With `every` > 1 only every `every`-th sample (and the last) is evaluated; the others are NaN. The
    planner needs u only at its IK waypoints, and evaluating ruckig at every physics step cost more than
    the rest of the profile."""
    eps = 1e-9
    s = limits.time_scale
    v = min(CART_V / max(distance, eps), ROT_V / max(abs(dyaw), eps)) * limits.speed * s
    a = min(CART_A / max(distance, eps), ROT_A / max(abs(dyaw), eps)) * limits.speed * s * s
    j = min(CART_J / max(distance, eps), ROT_J / max(abs(dyaw), eps)) * limits.speed * s * s * s
    otg = ruckig.Ruckig(1)
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    result = otg.calculate(inp, traj)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise Unreachable(f"trajectory generation failed ({result})")
    duration = traj.duration
    times = np.arange(dt, duration + dt * 0.5, dt)
    if len(times) == 0 or times[-1] < duration:
        times = np.append(times, duration)
    us, uds = [math.nan] * len(times), [math.nan] * len(times)
    for i in [*range(every - 1, len(times), every), len(times) - 1]:
        pos, vel, _acc = traj.at_time(min(float(times[i]), duration))
        us[i] = pos[0]
        uds[i] = vel[0]
    scale = max(distance, eps)
    peaks = {"velocity": v * scale, "acceleration": a * scale, "jerk": j * scale, "duration_s": duration}
    return np.clip(np.array(us), 0.0, 1.0), np.array(uds), peaks


def plan_line(kin: PandaKinematics, q_start: np.ndarray, start: np.ndarray, target: np.ndarray,
              yaw_start: float, yaw_target: float, limits: MotionLimits, dt: float) -> JointPath:
    """Plan a straight line from `start` to `target` with yaw interpolated; slow down until joint limits hold."""
    dyaw = wrap_angle(yaw_target - yaw_start)
    distance = float(np.linalg.norm(target - start))
    final = kin.solve(target, down_orientation(yaw_target), q_start)
    if not final.ok:
        for seed in (READY_Q, _seed_toward(target)):
            alt = kin.solve(target, down_orientation(yaw_target), seed, max_iterations=120)
            if alt.ok:
                final = alt
                break
    if not final.ok:
        raise Unreachable(f"no joint solution reaches [{target[0]:.3f}, {target[1]:.3f}, {target[2]:.3f}] with the "
                          f"gripper pointing down (best {final.position_error * 1000:.1f} mm away)")
    current = limits.slowed(_initial_time_scale(kin, q_start, start, target, yaw_start, dyaw, distance, limits, dt))
    for _ in range(8):
        us, _uds, peaks = _profile(distance, dyaw, current, dt, every=WAYPOINT_EVERY)
        way_idx = list(range(WAYPOINT_EVERY - 1, len(us), WAYPOINT_EVERY))
        if not way_idx or way_idx[-1] != len(us) - 1:
            way_idx.append(len(us) - 1)
        q_way: list[np.ndarray] = []
        seed = q_start
        for idx in way_idx:
            u = us[idx]
            point = start + (target - start) * u
            # No null-space pull along the path: min-norm steps keep the redundant motion smooth. One tolerance
            # for every waypoint, so residual IK errors vary smoothly and do not show up as acceleration spikes.
            res = kin.solve(point, down_orientation(yaw_start + dyaw * u), seed, null_gain=0.0)
            if not res.ok:
                raise Unreachable(f"the straight line passes through [{point[0]:.3f}, {point[1]:.3f}, {point[2]:.3f}], "
                                  f"which cannot be reached with the gripper down; go around it in two moves")
            q_way.append(res.q)
            seed = res.q
        q = _interpolate(q_start, np.array(way_idx), np.array(q_way), len(us))
        qd = np.gradient(np.vstack([q_start, q]), dt, axis=0)[1:]
        qdd = np.diff(qd, axis=0, prepend=np.zeros((1, 7))) / dt  # from rest; the end is ~0 by the profile
        v_ratio = float(np.max(np.abs(qd) / limits.joint_velocity))
        # Velocity jumps at the waypoints: judge acceleration averaged over one waypoint interval.
        a_ratio = float(np.max(np.abs(_smooth(qdd, WAYPOINT_EVERY)) / limits.joint_acceleration))
        if v_ratio <= 0.95 and a_ratio <= 0.95:
            return JointPath(q, qd, len(us) * dt, peaks, current)
        factor = min(0.95 / max(v_ratio, 1e-9), math.sqrt(0.95 / max(a_ratio, 1e-9)), 0.97)
        current = current.slowed(factor)
    raise Unreachable("the motion would exceed the joint velocity limits even at low speed (near a singularity); "
                      "choose a target farther from the base or the arm's edge")


def _initial_time_scale(kin: PandaKinematics, q_start: np.ndarray, start: np.ndarray, target: np.ndarray,
                        yaw_start: float, dyaw: float, distance: float, limits: MotionLimits, dt: float) -> float:
    """Estimate the slow-down a path needs from a coarse pass (8 IK samples), so the full-resolution pass
    usually succeeds the first time. Uses q(u): qd = q'(u) u_dot, qdd = q''(u) u_dot^2 + q'(u) u_ddot."""
    samples = np.linspace(0.0, 1.0, 9)
    qs = [q_start]
    for u in samples[1:]:
        res = kin.solve(start + (target - start) * u, down_orientation(yaw_start + dyaw * u), qs[-1], null_gain=0.0,
                        pos_tol=2e-4, rot_tol=2e-3)
        qs.append(res.q)
    q = np.array(qs)
    du = samples[1] - samples[0]
    dq = np.abs(np.diff(q, axis=0) / du).max(axis=0)
    ddq = np.abs(np.diff(q, n=2, axis=0) / du**2).max(axis=0) if len(q) > 2 else np.zeros(7)
    us, uds, _ = _profile(distance, dyaw, limits, dt)
    u_dot = float(np.max(np.abs(uds)))
    u_ddot = float(np.max(np.abs(np.diff(uds)) / dt)) if len(uds) > 1 else 0.0
    v_ratio = float(np.max(dq * u_dot / limits.joint_velocity))
    a_ratio = float(np.max((ddq * u_dot**2 + dq * u_ddot) / limits.joint_acceleration))
    return min(1.0, 0.9 / max(v_ratio, 1e-9), math.sqrt(0.9 / max(a_ratio, 1e-9)))


def _seed_toward(target: np.ndarray) -> np.ndarray:
    seed = READY_Q.copy()
    seed[0] = math.atan2(target[1], target[0])
    return seed


def _interpolate(q_start: np.ndarray, idx: np.ndarray, q_way: np.ndarray, n: int) -> np.ndarray:
    """Piecewise-linear joint interpolation between IK waypoints, one row per physics step."""
    knots = np.concatenate([[-1], idx])
    values = np.vstack([q_start, q_way])
    steps = np.arange(n)
    return np.stack([np.interp(steps, knots, values[:, j]) for j in range(7)], axis=1)


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    if len(values) < window:
        return values
    kernel = np.ones(window) / window
    return np.stack([np.convolve(values[:, j], kernel, mode="same") for j in range(values.shape[1])], axis=1)
