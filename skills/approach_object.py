import math

SKILL_METADATA = {
    "name": "approach_object",
    "description": "Move the open gripper to hover directly above a named object at a given height above its "
                   "top, aligned with the object's rotation, ready to descend and grasp it.",
    "tags": ["motion", "perception", "primitive"],
}


def run(robot, object_name="cube_red", height=0.08):
    """Hover `height` metres above the top of `object_name`; True when reached."""
    obs = robot.get_observation()
    if object_name not in obs["objects"]:
        robot.log("approach_object: unknown object " + str(object_name) + "; objects are " +
                  ", ".join(robot.list_objects()))
        return False
    obj = obs["objects"][object_name]
    x, y, z = obj["position"]
    yaw = None
    if obj["shape"] == "box":
        quarter = math.pi / 2
        yaw = (obj["yaw"] + quarter / 2) % quarter - quarter / 2
    robot.open_gripper(0.08)
    return robot.move_ee([x, y, z + obj["size"][2] / 2 + height], pos_tolerance=0.003, yaw=yaw)
