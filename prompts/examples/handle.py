import math

SKILL_METADATA = {"name": "grasp_fixture_handle", "description": "Grasp the handle of a drawer or lidded box, report its joint state, and let go.", "tags": ["handle", "fixture"]}

def run(robot, fixture="drawer"):
    pose = robot.get_handle_pose(fixture)
    x, y, z = pose["position"]
    above = 0.015 if "hinge" in pose else 0.0
    robot.open_gripper(0.08)
    robot.move_ee([x, y, z + 0.1], yaw=pose["yaw"])
    robot.move_ee([x, y, z + above], yaw=pose["yaw"], pos_tolerance=0.003)
    held = robot.close_gripper()
    state = robot.get_joint_state(fixture)
    robot.log(f"{fixture} handle held: {held}, joint {state['position']:.4f}, open {state['open_fraction']:.2f}")
    robot.open_gripper(0.08)
    ee = robot.get_ee_position()
    robot.move_ee([ee[0], ee[1], ee[2] + 0.08])
    return held
