SKILL_METADATA = {
    "name": "close_gripper_skill",
    "description": "Close the gripper fingers until they touch an object, grasping it; reports whether an "
                   "object is now held between the fingers.",
    "tags": ["gripper", "grasp", "primitive"],
}


def run(robot, steps=200):
    """Returns True when something is held."""
    return robot.close_gripper(steps)
