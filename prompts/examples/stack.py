import math

SKILL_METADATA = {"name": "stack_cubes", "description": "Pick up one cube and set it centred on top of another cube.", "tags": ["stack", "cube"]}

def run(robot, top_cube="cube_red", bottom_cube="cube_green"):
    objects = robot.get_observation()["objects"]
    bottom = robot.get_object_position(bottom_cube)
    z = bottom[2] + (objects[bottom_cube]["size"][2] + objects[top_cube]["size"][2]) / 2
    if not skills.call("pick_and_place_cube", cube_name=top_cube, target_xy=[bottom[0], bottom[1]], target_z=z):
        robot.log("pick_and_place_cube failed")
        return False
    top = robot.get_object_position(top_cube)
    error = math.hypot(top[0] - bottom[0], top[1] - bottom[1])
    robot.log(f"{top_cube} at {top}, xy error {error:.4f} m")
    return error < 0.01 and abs(top[2] - z) < 0.01
