SKILL_METADATA = {
    "name": "move_to_position",
    "description": "Move the gripper (end effector) in a straight line to a target x, y, z position in metres, "
                   "pointing down, optionally rotated by a yaw angle.",
    "tags": ["motion", "primitive"],
}


def run(robot, target_xyz=(0.5, 0.0, 0.2), yaw=None, pos_tolerance=0.005, timeout_s=10.0):
    """Returns True when the gripper ends within pos_tolerance of the target."""
    ok = robot.move_ee(list(target_xyz), pos_tolerance=pos_tolerance, timeout_s=timeout_s, yaw=yaw)
    if not ok:
        robot.log("move_to_position: could not reach " + str(list(target_xyz)))
    return ok
