import math

SKILL_METADATA = {"name": "push_object_to", "description": "Push an object too wide to grasp along the table, the fingers flat against the face it is pushed by, until its centre is at a target x, y.", "tags": ["push"]}

def run(robot, obj="block", target_xy=[0.45, 0.05]):
    o = robot.get_observation()["objects"][obj]
    x, y, _ = o["position"]
    sx, sy, sz = o["size"]
    distance = math.hypot(target_xy[0] - x, target_xy[1] - y)
    if distance < 0.005:
        return True
    dx, dy = (target_xy[0] - x) / distance, (target_xy[1] - y) / distance
    # the face pushed is the one whose normal is nearest the push; the fingers lie flat along it
    c, s = math.cos(o["yaw"]), math.sin(o["yaw"])
    along_x, along_y = dx * c + dy * s, dy * c - dx * s
    if abs(along_x) * sy >= abs(along_y) * sx:
        yaw, reach = math.atan2(s, c), sx / 2 / abs(along_x)
    else:
        yaw, reach = math.atan2(c, -s), sy / 2 / abs(along_y)
    while yaw > math.pi / 2:
        yaw -= math.pi
    while yaw < -math.pi / 2:
        yaw += math.pi
    back = reach + 0.04
    h = min(sz / 2, 0.03)
    px, py = x - back * dx, y - back * dy
    robot.open_gripper(0.04)
    robot.move_ee([px, py, sz + 0.08], yaw=yaw)
    robot.move_ee([px, py, h], yaw=yaw)
    robot.move_ee_linear([px + (distance + 0.03) * dx, py + (distance + 0.03) * dy, h], max_force=40, yaw=yaw)
    ee = robot.get_ee_position()
    robot.move_ee([ee[0] - 0.02 * dx, ee[1] - 0.02 * dy, h])
    robot.move_ee([ee[0] - 0.02 * dx, ee[1] - 0.02 * dy, sz + 0.08])
    p = robot.get_object_position(obj)
    error = math.hypot(p[0] - target_xy[0], p[1] - target_xy[1])
    robot.log(f"{obj} at {p}, {error:.4f} m from {target_xy}")
    return error < 0.02
