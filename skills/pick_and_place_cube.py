import math

SKILL_METADATA = {
    "name": "pick_and_place_cube",
    "description": "Pick up a named cube (or other object) and set it down at a target x, y position, with its "
                   "centre at height target_z (default: resting on the table, or the z of an [x, y, z] target_xy). "
                   "Use it for moving, stacking (target_z = height of the top of the lower cube + half a cube) and "
                   "placing into the box.",
    "tags": ["manipulation", "pick", "place", "stack"],
}


FINGER_REACH = 0.055  # from the held object's centre to a finger's outer face, the fingers open 8 cm
FINGER_HALF_WIDTH = 0.012  # half the width of a finger pad, across the closing direction
FINGER_HALF_THICKNESS = 0.0075  # half a finger's thickness, along the closing direction


def footprint_corners(cx, cy, yaw, hx, hy):
    c, s = math.cos(yaw), math.sin(yaw)
    return [(cx + c * a - s * b, cy + s * a + c * b) for a, b in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]


def footprints_overlap(p, q):
    """Whether two convex footprints (corner lists) overlap: no separating axis among their edges' normals."""
    for poly in (p, q):
        for i in range(len(poly)):
            x1, y1 = poly[i]
            x2, y2 = poly[(i + 1) % len(poly)]
            nx, ny = y1 - y2, x2 - x1
            a = [nx * x + ny * y for x, y in p]
            b = [nx * x + ny * y for x, y in q]
            if max(a) < min(b) or max(b) < min(a):
                return False
    return True


def fingers_blocked(obs, name, tx, ty, hand_yaw):
    """Whether the open fingers, closing across the hand's yaw at the target, would meet another object's
    footprint (a cube set 5 mm beside a block: the finger between them pushed the block 1-3 cm)."""
    c, s = -math.sin(hand_yaw), math.cos(hand_yaw)  # the direction the fingers close along
    middle = FINGER_REACH - FINGER_HALF_THICKNESS  # from the held object's centre to a finger's middle
    pads = [footprint_corners(tx + k * middle * c, ty + k * middle * s, hand_yaw, FINGER_HALF_WIDTH,
                              FINGER_HALF_THICKNESS) for k in (1, -1)]
    for other, o in obs["objects"].items():
        if other == name:
            continue
        ox, oy, _ = o["position"]
        if o["shape"] == "cylinder":
            r = o["size"][0] / 2
            foot = footprint_corners(ox, oy, 0.0, r, r)
        else:
            foot = footprint_corners(ox, oy, o.get("yaw", 0.0), o["size"][0] / 2, o["size"][1] / 2)
        if any(footprints_overlap(pad, foot) for pad in pads):
            return True
    return False


def run(robot, cube_name="cube_red", target_xy=(0.5, 0.0), target_z=None, target_yaw=0.0, clearance=0.04):
    """Picks `cube_name`, carries it above everything on the table and releases it at target_xy / target_z.

    Returns True when the object ends within 1 cm of the target in x and y and within 1 cm of target_z.
    `target_xy` may be [x, y, z]: with no target_z, its z is the centre height. With `target_yaw` at its default
    (no yaw asked), an object square in plan is set down turned a quarter when only that keeps the open fingers
    off a neighbour at the target.
    """
    obs = robot.get_observation()
    if cube_name not in obs["objects"]:
        robot.log("pick_and_place_cube: unknown object " + str(cube_name) + "; movable objects are " +
                  ", ".join(obs["objects"].keys()))
        return False
    obj = obs["objects"][cube_name]
    height = obj["size"][2]
    x, y, z = obj["position"]
    tx, ty = float(target_xy[0]), float(target_xy[1])
    if target_z is None and len(target_xy) > 2:
        target_z = target_xy[2]  # an [x, y, z] target: small models pass one where [x, y] is asked for
    place_z = height / 2 if target_z is None else float(target_z)
    yaw = None
    if obj["shape"] == "box":
        quarter = math.pi / 2
        yaw = (obj["yaw"] + quarter / 2) % quarter - quarter / 2

    # Travel high enough that the held object clears everything on the table.
    tallest = 0.0
    for other in obs["objects"].values():
        tallest = max(tallest, other["position"][2] + other["size"][2] / 2)
    if obs["box"] is not None:
        tallest = max(tallest, obs["box"]["position"][2] + obs["box"]["size"][2])
    high = max(tallest + height + clearance, z + 0.08, place_z + 0.08)

    robot.open_gripper(0.08)
    if not robot.move_ee([x, y, high], pos_tolerance=0.003, yaw=yaw):
        robot.log("pick_and_place_cube: cannot reach above " + cube_name)
        return False
    if not robot.move_ee([x, y, z], pos_tolerance=0.003):
        robot.log("pick_and_place_cube: cannot reach the grasp pose of " + cube_name)
        return False
    if not robot.close_gripper():
        robot.log("pick_and_place_cube: grasp of " + cube_name + " failed")
        robot.open_gripper(0.08)
        robot.move_ee([x, y, high], pos_tolerance=0.01)
        return False
    robot.move_ee([x, y, high], pos_tolerance=0.003)
    if robot.get_object_position(cube_name)[2] < z + 0.05:
        robot.log("pick_and_place_cube: " + cube_name + " slipped out of the gripper while lifting")
        robot.open_gripper(0.08)
        return False
    # With no yaw asked (target_yaw at its default), an object square in plan may end turned a quarter, which
    # looks the same: set it down with the fingers closing along the other axis when only that keeps them clear
    # of its neighbours. An asked yaw (a turn) is kept as asked.
    square = (yaw is not None and abs(obj["size"][0] - obj["size"][1]) < 1e-3) or obj["shape"] == "cylinder"
    if target_yaw == 0.0 and square:
        turned = math.pi / 2
        if fingers_blocked(obs, cube_name, tx, ty, target_yaw) and not fingers_blocked(obs, cube_name, tx, ty, turned):
            robot.log("pick_and_place_cube: the fingers would meet a neighbour at the target; set down turned a quarter")
            target_yaw = turned
    if not robot.move_ee([tx, ty, high], pos_tolerance=0.003, yaw=target_yaw):
        robot.log("pick_and_place_cube: cannot reach above the target " + str([tx, ty]))
        return False
    # Correct for the object's small shift in the hand during transit.
    held = robot.get_object_position(cube_name)
    ee = robot.get_ee_position()
    dx, dy, dz = ee[0] - held[0], ee[1] - held[1], ee[2] - held[2]
    robot.move_ee([tx + dx, ty + dy, place_z + dz + 0.01], pos_tolerance=0.003)
    robot.move_ee([tx + dx, ty + dy, place_z + dz + 0.0005], pos_tolerance=0.003)
    robot.open_gripper(0.08)
    ee = robot.get_ee_position()
    robot.move_ee([ee[0], ee[1], high], pos_tolerance=0.005)
    final = robot.get_object_position(cube_name)
    error_xy = math.sqrt((final[0] - tx) ** 2 + (final[1] - ty) ** 2)
    ok = error_xy < 0.01 and abs(final[2] - place_z) < 0.01
    robot.log("pick_and_place_cube: " + cube_name + " at " + str([round(v, 3) for v in final]) +
              " (target " + str([round(tx, 3), round(ty, 3), round(place_z, 3)]) + ", xy error " +
              str(round(error_xy * 1000, 1)) + " mm)")
    return ok
