import math

SKILL_METADATA = {"name": "place_cubes_at_targets", "description": "Move several cubes, one after another, each to its own target: [x, y] sets it on the table, [x, y, z] sets its centre at height z (0.075 on top of a 5 cm cube).", "tags": ["place", "arrange", "cube"]}

def run(robot, cube_names=["cube_red", "cube_green", "cube_blue"], targets=[[0.4, 0.1], [0.465, 0.1], [0.4325, 0.1, 0.075]]):
    for name, target in zip(cube_names, targets):
        z = target[2] if len(target) > 2 else None
        if not skills.call("pick_and_place_cube", cube_name=name, target_xy=[target[0], target[1]], target_z=z):
            robot.log(f"pick_and_place_cube failed for {name}")
            return False
    for name, target in zip(cube_names, targets):
        p = robot.get_object_position(name)
        error = math.hypot(p[0] - target[0], p[1] - target[1])
        robot.log(f"{name} at {p}, xy error {error:.4f} m")
        if error > 0.01:
            return False
    return True
