"""The seed pick-and-place keeps the open fingers off the neighbours at the target (physics, sandboxed).

A cube set a few millimetres beside another object along the axis the fingers close on put a finger between
the two: the finger pushed the neighbour 0.4-3.1 cm (a cube set against a pushed block, 5-20 mm gaps, every
seeded layout tried). An object square in plan looks the same turned a quarter, so the skill sets it down with
the fingers closing along the other axis when only that keeps them clear. The cases are drawn from seeded
layouts (the side and gap each free there), not chosen.
"""

from __future__ import annotations

import json
import math

import pytest

from rvlab.cli import main

GAPS = (0.005, 0.01, 0.02)
SIDES = ((0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (-1.0, 0.0))
SKILL = '''
SKILL_METADATA = {"name": "set_beside", "description": "Set a cube down at a spot beside another object.", "tags": []}

def run(robot, cube_name="cube_red", target_xy=[0.5, 0.0]):
    return skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=target_xy)
'''


def _cases(scene: str, moved: str, neighbour: str, count: int) -> list[tuple[int, list[float], str]]:
    """(seed, target, neighbour) where `moved` set `gap` beside `neighbour` on a side is a free spot (the
    layout's geometry, no physics), one per seed, the side and gap drawn in turn."""
    from rvlab.agents.curriculum import geometry_problems
    from rvlab.goals.observe import seeded_observation

    out: list[tuple[int, list[float], str]] = []
    for seed in range(1, 80):
        obs = seeded_observation(scene, seed)
        other, cube = obs["objects"][neighbour], obs["objects"][moved]
        for k in range(len(SIDES)):
            sx, sy = SIDES[(seed + k) % len(SIDES)]
            gap = GAPS[seed % len(GAPS)]
            # the neighbour's extent along the side, turned as it stands
            yaw = other["yaw"]
            half = abs(sx * math.cos(yaw) + sy * math.sin(yaw)) * other["size"][0] / 2 + \
                abs(sy * math.cos(yaw) - sx * math.sin(yaw)) * other["size"][1] / 2
            reach = half + gap + cube["size"][0] / 2
            target = [round(other["position"][0] + sx * reach, 4), round(other["position"][1] + sy * reach, 4)]
            checks = [{"check": "near_xy", "obj": moved, "xy": target, "tol": 0.01},
                      {"check": "on_table", "obj": moved, "tol": 0.01}]
            if not geometry_problems(checks, obs) and abs(yaw) < 0.05:  # square to the axes: a face, not a corner
                out.append((seed, target, neighbour))
                break
        if len(out) == count:
            break
    return out


@pytest.mark.parametrize("scene, seed, target, neighbour",
                         [("workshop", *c) for c in _cases("workshop", "cube_red", "block", 3)] +
                         [("tabletop", *c) for c in _cases("tabletop", "cube_red", "cube_green", 2)])
def test_a_cube_set_beside_a_neighbour_leaves_the_neighbour_where_it_was(scene, seed, target, neighbour, tmp_path,
                                                                          capsys):
    skill = tmp_path / "set_beside.py"
    skill.write_text(SKILL, encoding="utf-8")
    code = main(["--home", str(tmp_path / "home"), "exec", str(skill), "--scene", scene, "--seed", str(seed),
                 "--kwargs", json.dumps({"cube_name": "cube_red", "target_xy": target}), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["returned"] is True, (data["error"], data["logs"])
    before, after = data["pre"]["objects"][neighbour]["position"], data["post"]["objects"][neighbour]["position"]
    assert math.dist(before[:2], after[:2]) < 0.003
    x, y, _ = data["post"]["objects"]["cube_red"]["position"]
    assert math.hypot(x - target[0], y - target[1]) < 0.01
