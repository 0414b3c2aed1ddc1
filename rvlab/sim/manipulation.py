"""Host-side reference manipulation through the robot API, for the motion benchmark and the sim tests.

Skills never use this module (they run in the sandbox); the seed skill `skills/pick_and_place_cube.py` follows
the same steps in skill code. Keeping a host-side copy lets `rvlab bench motion` measure the robot itself,
independent of the sandbox.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rvlab.sim.robot_api import RobotAPI

TRAVEL_CLEARANCE = 0.04  # m between the held object's bottom and the tallest thing on the table in transit


def grasp_yaw(object_yaw: float) -> float:
    """A cube looks the same every 90 degrees: pick the equivalent yaw closest to zero."""
    return (object_yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4


@dataclass
class PickPlaceOutcome:
    picked: bool
    placed: bool
    place_error_m: float
    ee_errors_m: list[float]


def travel_height(api: RobotAPI, held_height: float, *extra_z: float) -> float:
    obs = api.get_observation()
    tallest = max([o["position"][2] + o["size"][2] / 2 for o in obs["objects"].values()] + [0.0])
    if obs["box"] is not None:
        tallest = max(tallest, obs["box"]["position"][2] + obs["box"]["size"][2])
    return max([tallest + held_height + TRAVEL_CLEARANCE, *extra_z])


def pick_and_place(api: RobotAPI, name: str, target_xy: tuple[float, float], target_z: float | None = None,
                   target_yaw: float = 0.0) -> PickPlaceOutcome:
    errors: list[float] = []

    def move(xyz, yaw=None) -> bool:
        ok = api.move_ee(list(xyz), pos_tolerance=0.003, timeout_s=10.0, yaw=yaw)
        if api.last_move is not None:
            errors.append(api.last_move.error_m)
        return ok

    obs = api.get_observation()
    obj = obs["objects"][name]
    height = obj["size"][2]
    pos = obj["position"]
    yaw = grasp_yaw(obj["yaw"]) if obj["shape"] == "box" else None
    place_z = height / 2 if target_z is None else target_z
    high = travel_height(api, height, pos[2] + 0.08, place_z + 0.08)
    api.open_gripper(0.08)
    if not (move([pos[0], pos[1], high], yaw) and move(pos)):
        return PickPlaceOutcome(False, False, math.inf, errors)
    held = api.close_gripper()
    move([pos[0], pos[1], high])
    lifted = api.get_object_position(name)[2] > pos[2] + 0.05
    if not (held and lifted):
        api.open_gripper(0.08)
        return PickPlaceOutcome(False, False, math.inf, errors)
    move([target_xy[0], target_xy[1], high], target_yaw)
    # Correct for the object's offset in the hand (it can shift a millimetre or two in transit).
    cube, ee = api.get_object_position(name), api.get_ee_position()
    dx, dy, dz = ee[0] - cube[0], ee[1] - cube[1], ee[2] - cube[2]
    move([target_xy[0] + dx, target_xy[1] + dy, place_z + dz + 0.01])
    move([target_xy[0] + dx, target_xy[1] + dy, place_z + dz + 0.0005])
    api.open_gripper(0.08)
    ee = api.get_ee_position()
    move([ee[0], ee[1], high])
    final = api.get_object_position(name)
    err = math.hypot(final[0] - target_xy[0], final[1] - target_xy[1])
    placed = err < 0.01 and abs(final[2] - place_z) < 0.005
    return PickPlaceOutcome(True, placed, err, errors)
