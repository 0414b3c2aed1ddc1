"""Host-side reference motions for drawers, lids, pushing and turning, through the robot API only.

Why here and not as seed skills: the seed skills stay the five of today, and opening, closing, pushing and
turning are for the agent to learn. These sequences exist so `rvlab bench motion` can measure the robot and
the physics on the new fixtures, and so tests show each task is possible with the API a skill has (every call
below is one a skill could make; nothing sets a joint or a pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rvlab.sim.manipulation import PickPlaceOutcome, grasp_yaw, pick_and_place
from rvlab.sim.robot_api import RobotAPI

APPROACH = 0.1  # m above a handle before going down to it
PUSH_GAP = 0.03  # m between the fingers and the object before a push starts
FINGER_HALF = 0.01  # m: half the fingers' thickness across the push, where they meet the object
PUSH_WIDTH = 0.04
"""The fingers' opening for a push: two contacts 4 cm apart keep the object from turning, and the fingers stay
clear of neighbours that fully open ones (8 cm and two fingers) strike; seen on the workshop, a push with the
fingers open 8 cm tipped the cube beside the block and stopped at 58 N, at 4 cm it ended 1 mm from its spot."""
OPEN_LID_DEG = 80.0  # short of upright: the hinge's friction holds the lid there and its handle stays in reach
ARC_STEP_DEG = 10.0  # a lid's arc in straight chords of this many degrees (sag under 1 mm at 15 cm)


@dataclass
class FixtureOutcome:
    ok: bool
    open_fraction: float


@dataclass
class PushOutcome:
    moved_m: float  # how far the object's centre moved
    error_m: float  # from the spot it was pushed to
    yaw_change: float


def _grasp_handle(api: RobotAPI, name: str, above: float = 0.0) -> bool:
    pose = api.get_handle_pose(name)
    x, y, z = pose["position"]
    api.open_gripper(0.08)
    return (api.move_ee([x, y, z + APPROACH], yaw=pose["yaw"], pos_tolerance=0.003)
            and api.move_ee([x, y, z + above], yaw=pose["yaw"], pos_tolerance=0.003)
            and api.close_gripper())


def _retreat(api: RobotAPI, dx: float = 0.0, dz: float = 0.08) -> None:
    api.open_gripper(0.08)
    ee = api.get_ee_position()
    api.move_ee([ee[0] + dx, ee[1], ee[2] + dz])


def open_drawer(api: RobotAPI, name: str, fraction: float = 1.0) -> FixtureOutcome:
    """Grasp the handle and pull it straight out along the drawer's axis."""
    state = api.get_joint_state(name)
    low, high = state["limits"]
    pull = max(0.0, low + fraction * (high - low) - state["position"])
    if not _grasp_handle(api, name):
        _retreat(api)
        return FixtureOutcome(False, api.get_joint_state(name)["open_fraction"])
    pose = api.get_handle_pose(name)
    (x, y, z), d = pose["position"], pose["pull_direction"]
    api.move_ee_linear([x + d[0] * pull, y + d[1] * pull, z], max_force=60.0, yaw=pose["yaw"])
    _retreat(api)
    reached = api.get_joint_state(name)["open_fraction"]
    return FixtureOutcome(reached >= fraction - 0.2, reached)


def close_drawer(api: RobotAPI, name: str) -> FixtureOutcome:
    """Closed fingers against the handle's end, then push along the axis until the drawer stops."""
    pose = api.get_handle_pose(name)
    (x, y, z), d = pose["position"], pose["pull_direction"]
    travel = api.get_joint_state(name)["position"]
    api.close_gripper()
    # start beyond the handle's end (half a handle plus the fingers) and push until the cabinet stops it
    reach = 0.045
    sx, sy = x + d[0] * reach, y + d[1] * reach
    ok = api.move_ee([sx, sy, z + APPROACH], yaw=pose["yaw"]) and api.move_ee([sx, sy, z], yaw=pose["yaw"])
    if ok:
        push = travel + reach + 0.01
        api.move_ee_linear([sx - d[0] * push, sy - d[1] * push, z], max_force=60.0, yaw=pose["yaw"])
    _retreat(api)
    fraction = api.get_joint_state(name)["open_fraction"]
    return FixtureOutcome(ok and fraction < 0.05, fraction)


def _lid_arc(api: RobotAPI, name: str, degrees: float) -> None:
    """Grasp the lid's handle and carry it round the hinge by `degrees` (positive opens) in straight chords."""
    up = 0.015  # grasp the fin near its top, clear of the lid's surface as it tilts
    if not _grasp_handle(api, name, above=up):
        return
    pose = api.get_handle_pose(name)
    (hx, hy, hz), (gx, gy, gz) = pose["position"], pose["hinge"]
    ox, oy = -pose["pull_direction"][0], -pose["pull_direction"][1]  # from the front towards the hinge
    radial = (hx - gx) * ox + (hy - gy) * oy  # < 0: the handle is in front of the hinge
    r = math.hypot(radial, hz + up - gz)
    start = math.atan2(hz + up - gz, -radial)
    steps = max(1, math.ceil(abs(degrees) / ARC_STEP_DEG))
    for k in range(1, steps + 1):
        a = start + math.radians(degrees) * k / steps
        along = -r * math.cos(a)  # along o from the hinge line (negative: in front of it)
        target = [hx + ox * (along - radial), hy + oy * (along - radial), gz + r * math.sin(a)]
        api.move_ee_linear(target, max_force=80.0, yaw=pose["yaw"], speed=0.2)
    _retreat(api, dz=0.04)


def open_lid(api: RobotAPI, name: str) -> FixtureOutcome:
    """Grasp the lid's fin and carry it up round the hinge to OPEN_LID_DEG, where it stays."""
    state = api.get_joint_state(name)
    goal = min(state["limits"][1], math.radians(OPEN_LID_DEG))
    _lid_arc(api, name, math.degrees(goal - state["position"]))
    api.wait(120)
    fraction = api.get_joint_state(name)["open_fraction"]
    return FixtureOutcome(api.get_joint_state(name)["position"] > math.radians(OPEN_LID_DEG) - 0.2, fraction)


def close_lid(api: RobotAPI, name: str) -> FixtureOutcome:
    """Grasp the fin and carry the lid back down onto the walls (a little past closed: the walls stop it)."""
    state = api.get_joint_state(name)
    _lid_arc(api, name, -math.degrees(state["position"]) - 5.0)
    api.wait(120)
    fraction = api.get_joint_state(name)["open_fraction"]
    return FixtureOutcome(fraction < 0.03, fraction)


def push_object(api: RobotAPI, name: str, direction: tuple[float, float], distance: float) -> PushOutcome:
    """Push an object across the table with the fingers PUSH_WIDTH apart across the push (two contacts keep it
    from turning), from a gap behind it, `distance` along `direction`."""
    obs = api.get_observation()["objects"][name]
    (x, y, z), yaw, size = obs["position"], obs["yaw"], obs["size"]
    norm = math.hypot(*direction)
    dx, dy = direction[0] / norm, direction[1] / norm
    rel = math.atan2(dy, dx) - yaw
    half = abs(size[0] / 2 * math.cos(rel)) + abs(size[1] / 2 * math.sin(rel))
    # the fingers spread across the push (perpendicular to the hand's yaw); the hand is the same turned by pi
    finger_yaw = (math.atan2(dy, dx) + math.pi / 2) % math.pi - math.pi / 2
    height = min(size[2] / 2, 0.03)
    back = half + PUSH_GAP + FINGER_HALF
    sx, sy = x - dx * back, y - dy * back
    api.open_gripper(PUSH_WIDTH)
    api.move_ee([sx, sy, size[2] + 0.08], yaw=finger_yaw)
    api.move_ee([sx, sy, height], yaw=finger_yaw)
    travel = PUSH_GAP + distance
    api.move_ee_linear([sx + dx * travel, sy + dy * travel, height], max_force=40.0, yaw=finger_yaw)
    ee = api.get_ee_position()
    api.move_ee([ee[0] - dx * 0.02, ee[1] - dy * 0.02, height])
    api.move_ee([ee[0] - dx * 0.02, ee[1] - dy * 0.02, size[2] + 0.08])
    after = api.get_object_pose(name)
    fx, fy = after["position"][0], after["position"][1]
    goal = (x + dx * distance, y + dy * distance)
    return PushOutcome(math.hypot(fx - x, fy - y), math.hypot(fx - goal[0], fy - goal[1]), after["yaw"] - yaw)


def turn_object(api: RobotAPI, name: str, angle: float) -> PickPlaceOutcome:
    """Pick the object, turn the hand by `angle` and put it back down where it was."""
    pose = api.get_object_pose(name)
    return pick_and_place(api, name, (pose["position"][0], pose["position"][1]),
                          target_yaw=grasp_yaw(pose["yaw"]) + angle)
