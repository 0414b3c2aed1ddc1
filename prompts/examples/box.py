import math

SKILL_METADATA = {"name": "put_cube_in_box", "description": "Pick up a cube and set it down inside the open box.", "tags": ["box", "place", "cube"]}

def run(robot, cube_name="cube_red"):
    box = robot.get_observation()["box"]
    size = robot.get_observation()["objects"][cube_name]["size"]
    bx, by, floor_z = box["position"]
    if not skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=[bx, by], target_z=floor_z + size[2] / 2):
        robot.log("pick_and_place_cube failed")
        return False
    p = robot.get_object_position(cube_name)
    inside = abs(p[0] - bx) < box["size"][0] / 2 and abs(p[1] - by) < box["size"][1] / 2
    robot.log(f"{cube_name} at {p}, inside box: {inside}")
    return inside
