SKILL_METADATA = {
    "name": "close_gripper_skill",
    "description": "Close the gripper fingers until they touch an object, grasping it; can report whether an "
                   "object is now held between the fingers.",
    "tags": ["gripper", "grasp", "primitive"],
}


def run(robot, steps=200, require_object=False):
    """Close the fingers. With require_object=True, returns True only when something is held; otherwise True
    once the gripper has closed (the log says whether it holds anything)."""
    held = robot.close_gripper(steps)
    robot.log("close_gripper_skill: " + ("holding an object" if held else "closed on nothing"))
    return held if require_object else True
