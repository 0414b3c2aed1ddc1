import math

SKILL_METADATA = {"name": "place_cubes_in_order", "description": "Move cubes one after another, each to its own target centre [x, y, z] (on the table, onto another cube, or into the box), in an order where every support is placed first; then check every centre.", "tags": ["compose", "place", "stack", "cube"]}

def run(robot, cube_names=["cube_yellow", "cube_red"], targets=[[0.39, 0.13, 0.025], [0.55, -0.1, 0.075]]):
    # one call per sub-goal, in the order of the sub-goals: cube_yellow to a spot on the table, then cube_red onto cube_green
    for name, target in zip(cube_names, targets):
        z = target[2] if len(target) > 2 else None  # [x, y] sets it on the table
        if not skills.call("pick_and_place_cube", cube_name=name, target_xy=[target[0], target[1]], target_z=z):
            robot.log(f"pick_and_place_cube failed for {name}")
            return False
    ok = True
    for name, target in zip(cube_names, targets):
        p = robot.get_object_position(name)
        error = math.dist(p[:len(target)], target)
        robot.log(f"{name} at {p}, {error:.4f} m from its target {target}")
        ok = ok and error < 0.01
    return ok
