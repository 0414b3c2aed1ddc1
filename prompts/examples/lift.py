import math

SKILL_METADATA = {"name": "lift_object", "description": "Grasp an object from above and hold it in the gripper, its centre raised by at least min_rise.", "tags": ["lift", "grasp", "hold"]}

def run(robot, object_name="cube_red", min_rise=0.15):
    obj = robot.get_observation()["objects"][object_name]
    x, y, z = obj["position"]
    yaw = (obj["yaw"] + math.pi / 4) % (math.pi / 2) - math.pi / 4  # fingers square to the object's sides
    robot.open_gripper(0.08)
    if not robot.move_ee([x, y, z + 0.1], pos_tolerance=0.003, yaw=yaw) or not robot.move_ee([x, y, z], pos_tolerance=0.003):
        robot.log(f"cannot reach {object_name}")
        return False
    if not robot.close_gripper():
        robot.log(f"grasp of {object_name} failed")
        return False
    robot.move_ee([x, y, z + min_rise + 0.02], pos_tolerance=0.003)  # keep holding: never open the gripper
    p = robot.get_object_position(object_name)
    robot.log(f"{object_name} at {p}, rose {p[2] - z:.4f} m (at least {min_rise} wanted)")
    return p[2] - z >= min_rise
