import math

SKILL_METADATA = {"name": "place_cubes_at_targets", "description": "Move several cubes, one after another, each to its own target centre [x, y, z] (z = 0.025 on the table, 0.075 on top of one cube).", "tags": ["place", "arrange", "cube"]}

def run(robot, cube_names=["cube_red", "cube_green", "cube_blue"], targets=[[0.4, 0.1, 0.025], [0.48, 0.1, 0.025], [0.44, 0.1, 0.075]]):
    for name, target in zip(cube_names, targets):
        if not skills.call("pick_and_place_cube", cube_name=name, target_xy=[target[0], target[1]], target_z=target[2]):
            robot.log(f"pick_and_place_cube failed for {name}")
            return False
    ok = True
    for name, target in zip(cube_names, targets):
        p = robot.get_object_position(name)
        error = math.hypot(p[0] - target[0], p[1] - target[1])
        robot.log(f"{name} at {p}, xy error {error:.4f} m")
        ok = ok and error < 0.01 and abs(p[2] - target[2]) < 0.01
    return ok
