import math

SKILL_METADATA = {"name": "carry_fixture_handle", "description": "Grasp the handle of a drawer or lidded box, carry it by a travel from where it is (metres along a drawer's pull direction, radians round a lid's hinge; + opens, - closes), then let go.", "tags": ["handle", "fixture"]}

def run(robot, fixture="drawer", travel=0.03):
    pose = robot.get_handle_pose(fixture)
    x, y, z = pose["position"]
    u = pose["pull_direction"]
    lid = "hinge" in pose
    start = robot.get_joint_state(fixture)["position"]
    robot.open_gripper(0.08)
    robot.move_ee([x, y, z + 0.1], yaw=pose["yaw"])
    robot.move_ee([x, y, z + (0.015 if lid else 0.0)], yaw=pose["yaw"], pos_tolerance=0.003)
    if not robot.close_gripper():
        robot.log(f"could not grasp the handle of {fixture}")
        return False
    if lid:
        hinge = pose["hinge"]
        g = robot.get_ee_position()
        s = (g[0] - hinge[0]) * u[0] + (g[1] - hinge[1]) * u[1]
        r = math.hypot(s, g[2] - hinge[2])
        a0 = math.atan2(g[2] - hinge[2], s)
        steps = max(1, math.ceil(abs(math.degrees(travel)) / 10))
        for k in range(1, steps + 1):
            a = a0 + travel * k / steps
            robot.move_ee_linear([hinge[0] + r * math.cos(a) * u[0], hinge[1] + r * math.cos(a) * u[1],
                                  hinge[2] + r * math.sin(a)], yaw=pose["yaw"], speed=0.2, max_force=80)
    else:
        robot.move_ee_linear([x + travel * u[0], y + travel * u[1], z], yaw=pose["yaw"])
    robot.open_gripper(0.08)
    ee = robot.get_ee_position()
    robot.move_ee([ee[0], ee[1], ee[2] + 0.08])
    robot.wait(120)
    end = robot.get_joint_state(fixture)["position"]
    robot.log(f"{fixture} joint {start:.4f} -> {end:.4f}, asked to carry it {travel:+.4f}")
    return abs(end - start - travel) <= max(0.01, 0.15 * abs(travel))
