import math

SKILL_METADATA = {"name": "place_cubes_in_order", "description": "Move cubes one after another, each to its own target centre [x, y, z], every support first.", "tags": ["compose", "place", "stack", "cube"]}

def run(robot, cube_names=["cube_yellow", "cube_red"], targets=[[0.39, 0.13, 0.025], [0.55, -0.1, 0.075]]):
    for name, target in zip(cube_names, targets):
        z = target[2] if len(target) > 2 else None
        if not skills.call("pick_and_place_cube", cube_name=name, target_xy=target[:2], target_z=z):
            robot.log(f"pick_and_place_cube failed for {name}")
            return False
    final = dict(zip(cube_names, targets))  # a cube moved twice is judged where it ends
    errors = [math.dist(robot.get_object_position(n)[:len(t)], t) for n, t in final.items()]
    robot.log(f"errors from the targets: {errors}")
    return max(errors) < 0.01
