import math

SKILL_METADATA = {"name": "turn_cube_in_place", "description": "Pick a cube up and set it back down on the same spot turned by an angle (radians, + counter-clockwise) from its yaw now.", "tags": ["turn", "yaw", "cube"]}

def run(robot, cube_name="cube_red", angle=0.5):
    pose = robot.get_object_pose(cube_name)
    x, y, _ = pose["position"]
    if not skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=[x, y], target_yaw=pose["yaw"] + angle):
        robot.log("pick_and_place_cube failed")
        return False
    turned = robot.get_object_pose(cube_name)["yaw"] - pose["yaw"]
    off = (turned - angle + math.pi) % (2 * math.pi) - math.pi
    robot.log(f"{cube_name} turned {turned:.4f} rad (asked {angle:.4f}), off by {off:.4f}")
    return abs(off) < 0.1
