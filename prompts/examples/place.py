import math

SKILL_METADATA = {"name": "place_cube_at", "description": "Pick up a cube and set it down on the table at a target x, y position.", "tags": ["place", "cube"]}

def run(robot, cube_name="cube_red", target_xy=[0.5, 0.1]):
    if not skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=target_xy):
        robot.log("pick_and_place_cube failed")
        return False
    p = robot.get_object_position(cube_name)
    error = math.hypot(p[0] - target_xy[0], p[1] - target_xy[1])
    robot.log(f"{cube_name} at {p}, xy error {error:.4f} m")
    return error < 0.01
