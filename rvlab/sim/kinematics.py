"""Accurate inverse kinematics for the Panda's grasp point, on a private kinematic copy of the robot.

PyBullet's `calculateInverseKinematics` with default settings misses by centimetres. This solver runs damped
least squares on position and orientation with a null-space pull toward the ready pose, on an analytic model
of the arm (so evaluations never disturb the physics world), and converges to well under a millimetre in a
few iterations when seeded from the previous waypoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ARM_JOINTS = list(range(7))
FINGER_JOINTS = (9, 10)
EE_LINK = 11  # panda_grasptarget
READY_Q = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
Q_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
# Franka limits (datasheet) used by the trajectory generator.
QD_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
QDD_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
QDDD_MAX = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
LIMIT_MARGIN = 0.02  # rad kept clear of the hard joint limits


def down_orientation(yaw: float) -> np.ndarray:
    """Rotation matrix of the grasp frame pointing straight down with the fingers rotated by `yaw`."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    # x along (cos yaw, sin yaw), z pointing down.
    return np.array([[cy, sy, 0.0], [sy, -cy, 0.0], [0.0, 0.0, -1.0]])


def _rotation_error(r_target: np.ndarray, r_current: np.ndarray) -> np.ndarray:
    """Axis-angle vector rotating the current frame onto the target (world coordinates)."""
    r_err = r_target @ r_current.T
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r_err.tolist()  # plain floats: 3x3 numpy is slow
    cos_angle = max(-1.0, min(1.0, (r00 + r11 + r22 - 1.0) / 2.0))
    angle = math.acos(cos_angle)
    if angle < 1e-9:
        return np.zeros(3)
    ax, ay, az = r21 - r12, r02 - r20, r10 - r01
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    if norm < 1e-9:  # angle near pi: pick the axis from the symmetric part
        sym = (r_err + np.eye(3)) / 2.0
        axis = sym[:, int(np.argmax(np.diag(sym)))]
        return axis / np.linalg.norm(axis) * angle
    k = angle / norm
    return np.array([ax * k, ay * k, az * k])


@dataclass
class IKResult:
    q: np.ndarray
    position_error: float  # metres
    orientation_error: float  # radians
    iterations: int

    @property
    def ok(self) -> bool:
        return self.position_error < 2e-4 and self.orientation_error < 5e-3


# Franka's published modified-DH parameters (a, d, alpha) for joints 1-7; the tool frame adds the flange
# (0.107 m), the hand's -45 degree mounting and the grasp point 0.105 m below the hand (as in panda.urdf).
DH = ((0.0, 0.333, 0.0), (0.0, 0.0, -math.pi / 2), (0.0, 0.316, math.pi / 2), (0.0825, 0.0, math.pi / 2),
      (-0.0825, 0.384, -math.pi / 2), (0.0, 0.0, math.pi / 2), (0.088, 0.0, math.pi / 2))
_C, _S = math.cos(-math.pi / 4), math.sin(-math.pi / 4)
TOOL = np.array([[_C, -_S, 0, 0], [_S, _C, 0, 0], [0, 0, 1, 0.107 + 0.105], [0, 0, 0, 1.0]])


_ROT_WEIGHT = 0.5  # orientation rows of the weighted least squares
_EYE7 = np.eye(7)
_Q_LOW_SAFE, _Q_HIGH_SAFE = Q_LOWER + LIMIT_MARGIN, Q_UPPER - LIMIT_MARGIN


# The constant parts of the seven link transforms, so one FK call is two trig calls on arrays, a few
# broadcast multiplies and seven 4x4 products (every IK iteration of every waypoint calls it).
_A = np.array([p[0] for p in DH])
_D = np.array([p[1] for p in DH])
_CA = np.cos([p[2] for p in DH])
_SA = np.sin([p[2] for p in DH])
_LINKS_TEMPLATE = np.zeros((7, 4, 4))
_LINKS_TEMPLATE[:, 0, 3] = _A
_LINKS_TEMPLATE[:, 1, 2] = -_SA
_LINKS_TEMPLATE[:, 1, 3] = -_D * _SA
_LINKS_TEMPLATE[:, 2, 2] = _CA
_LINKS_TEMPLATE[:, 2, 3] = _D * _CA
_LINKS_TEMPLATE[:, 3, 3] = 1.0


def _link_transforms(q: np.ndarray) -> np.ndarray:
    """The seven modified-DH link transforms for joint angles q, shape (7, 4, 4): rows [ct, -st, 0, a],
    [st ca, ct ca, -sa, -d sa], [st sa, ct sa, ca, d ca], [0, 0, 0, 1]."""
    ct, st = np.cos(q), np.sin(q)
    links = _LINKS_TEMPLATE.copy()
    links[:, 0, 0] = ct
    links[:, 0, 1] = -st
    links[:, 1, 0] = st * _CA
    links[:, 1, 1] = ct * _CA
    links[:, 2, 0] = st * _SA
    links[:, 2, 1] = ct * _SA
    return links


class PandaKinematics:
    """Analytic FK and Jacobian (numpy, no simulator calls) and DLS IK for the grasp point.

    The analytic model matches pybullet's panda.urdf to 1e-7 m (a test checks it against the physics robot);
    it is several times faster than asking pybullet, which matters because every waypoint of every motion is
    solved.
    """

    def __init__(self, base_position: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.base = np.array(base_position, dtype=float)
        self._base_frame = np.eye(4)
        self._base_frame[:3, 3] = self.base

    def close(self) -> None:
        """Nothing to release (kept for symmetry with the world's lifecycle)."""

    def _frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every joint's world frame, shape (7, 4, 4), and the grasp-point frame."""
        links = _link_transforms(np.asarray(q, dtype=float))
        frames = np.empty((7, 4, 4))
        t = self._base_frame
        for i in range(7):  # products written in place: no temporaries, the same arithmetic
            np.matmul(t, links[i], out=frames[i])
            t = frames[i]
        return frames, t @ TOOL

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grasp-point position and rotation matrix for joint angles q."""
        _, tool = self._frames(q)
        return tool[:3, 3].copy(), tool[:3, :3].copy()

    def forward_with_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        frames, tool = self._frames(q)
        return tool[:3, 3].copy(), tool[:3, :3].copy(), _jacobian(frames, tool[:3, 3])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.forward_with_jacobian(q)[2]

    def solve(self, target_pos: np.ndarray, target_rot: np.ndarray, seed: np.ndarray,
              max_iterations: int = 60, null_gain: float = 0.05, pos_tol: float = 2e-5,
              rot_tol: float = 5e-4) -> IKResult:
        """Damped least squares with a null-space pull toward READY_Q, clamped inside the joint limits.

        Each iteration first checks the pose and builds the Jacobian only if another step is needed: the
        last iteration of every solve is just that check, and solves run at every waypoint of every motion.
        """
        lower, upper = _Q_LOW_SAFE, _Q_HIGH_SAFE
        q = np.minimum(np.maximum(np.asarray(seed, dtype=float), lower), upper)
        err = np.empty(6)
        for it in range(1, max_iterations + 1):
            frames, tool = self._frames(q)
            pos = tool[:3, 3]
            e_pos = target_pos - pos
            e_rot = _rotation_error(target_rot, tool[:3, :3])
            pos_err, rot_err = math.sqrt(e_pos @ e_pos), math.sqrt(e_rot @ e_rot)
            if pos_err < pos_tol and rot_err < rot_tol:
                return IKResult(q, pos_err, rot_err, it)
            if it == max_iterations:
                return IKResult(q, pos_err, rot_err, it)
            jw = _jacobian(frames, pos)
            jw[3:] *= _ROT_WEIGHT  # weighted least squares: orientation counts half
            err[:3] = e_pos
            err[3:] = e_rot * (0.5 * _ROT_WEIGHT)
            damping = 1e-4 if pos_err < 0.05 else 1e-2
            gram = jw @ jw.T
            gram.flat[::7] += damping
            if null_gain and pos_err > 1e-3:  # near the goal the damped null-space term would fight convergence
                j_pinv = jw.T @ np.linalg.inv(gram)
                step = j_pinv @ err + (_EYE7 - j_pinv @ jw) @ (null_gain * (READY_Q - q))
            else:
                step = jw.T @ np.linalg.solve(gram, err)
            max_step = float(np.abs(step).max())
            if max_step > 0.3:
                step *= 0.3 / max_step
            q = np.minimum(np.maximum(q + step, lower), upper)
        raise ValueError(f"max_iterations must be at least 1, not {max_iterations}")


def _jacobian(frames: np.ndarray, p_e: np.ndarray) -> np.ndarray:
    """Geometric Jacobian (6 x 7) of the point p_e from the joint frames (revolute joints about local z)."""
    z = frames[:, :3, 2]
    r = p_e - frames[:, :3, 3]
    jac = np.empty((6, 7))
    jac[0] = z[:, 1] * r[:, 2] - z[:, 2] * r[:, 1]  # z x r, written out: np.cross is slow on tiny arrays
    jac[1] = z[:, 2] * r[:, 0] - z[:, 0] * r[:, 2]
    jac[2] = z[:, 0] * r[:, 1] - z[:, 1] * r[:, 0]
    jac[3:] = z.T
    return jac
