SKILL_METADATA = {
    "name": "open_gripper_skill",
    "description": "Open the gripper fingers to a given width in metres (fully open is 0.08), releasing "
                   "anything held.",
    "tags": ["gripper", "primitive"],
}


def run(robot, width=0.08):
    """Returns True when the fingers reached the width (within 2 mm)."""
    robot.open_gripper(width)
    return abs(robot.get_gripper_width() - width) < 0.002
