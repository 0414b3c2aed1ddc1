import math

SKILL_METADATA = {"name": "place_cubes_at_targets", "description": "Move several cubes, one after another, each to its own target: [x, y] on the table, [x, y, z] with its centre at z.", "tags": ["place", "arrange", "cube"]}

def run(robot, cube_names=["cube_red", "cube_green", "cube_blue"], targets=[[0.4, 0.1], [0.465, 0.1], [0.4325, 0.1, 0.075]]):
    for name, target in zip(cube_names, targets):
        z = target[2] if len(target) > 2 else None
        if not skills.call("pick_and_place_cube", cube_name=name, target_xy=target[:2], target_z=z):
            robot.log(f"pick_and_place_cube failed for {name}")
            return False
    errors = [math.dist(robot.get_object_position(n)[:2], t[:2]) for n, t in zip(cube_names, targets)]
    robot.log(f"xy errors from the targets: {errors}")
    return max(errors) < 0.01
