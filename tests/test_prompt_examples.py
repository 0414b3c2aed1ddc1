"""The planner's few-shot examples (`prompts/examples/*.py`) are copied nearly verbatim by small models, so
each must be a correct skill: it passes the planner's static validation and, run in the sandbox on the
default scene with its own defaults, moves the cubes where it says and returns True."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rvlab.agents.planner import EXAMPLES, validate_skill
from rvlab.cli import main
from rvlab.agents.prompts import SkillInfo

PICK_AND_PLACE = SkillInfo("pick_and_place_cube", params={"cube_name": "cube_red", "target_xy": (0.5, 0.0),
                                                          "target_z": None, "target_yaw": 0.0, "clearance": 0.04})

EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "prompts" / "examples"


def test_every_matched_example_exists():
    assert sorted(p.stem for p in EXAMPLES_DIR.glob("*.py")) == sorted(EXAMPLES)


FIXTURE_EXAMPLES = ("handle", "push", "turn")
"""Examples run on the workshop scene: a fixture's handle carried, an object too wide to grasp pushed, a cube
turned where it stands."""


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_passes_static_validation_against_the_seed_skills(name):
    checked = validate_skill((EXAMPLES_DIR / f"{name}.py").read_text(),
                             known_objects=["cube_red", "cube_green", "cube_blue", "cube_yellow", "box", "block"],
                             skills=[PICK_AND_PLACE], known_fixtures=["drawer", "chest"])
    assert checked.problems == []


@pytest.mark.parametrize("name", [n for n in EXAMPLES if n not in FIXTURE_EXAMPLES])
def test_example_runs_in_the_sandbox_and_returns_true(name, tmp_path, capsys):
    code = main(["--home", str(tmp_path / "home"), "exec", str(EXAMPLES_DIR / f"{name}.py"), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["ended"] == "returned" and data["returned"] is True, (data["error"], data["logs"])
    moved = [n for n, o in data["post"]["objects"].items() if o["position"] != data["pre"]["objects"][n]["position"]]
    assert moved, "the example moved nothing"


@pytest.mark.parametrize("fixture, travel", [("drawer", 0.05), ("chest", 1.4)])
def test_handle_example_carries_each_kind_of_joint_by_its_travel(fixture, travel, tmp_path, capsys):
    """The fixture example, given a fixture and a travel as the prompt's parameters line gives them, grasps a
    drawer's or a lidded box's handle and carries the joint that far (a drawer along its pull direction, a lid
    round its hinge, where it settles a few degrees back) in physics, moving no object, and returns True."""
    code = main(["--home", str(tmp_path / "home"), "exec", str(EXAMPLES_DIR / "handle.py"), "--scene", "workshop",
                 "--kwargs", json.dumps({"fixture": fixture, "travel": travel}), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["ended"] == "returned" and data["returned"] is True, (data["error"], data["logs"])
    moved = data["post"]["articulated"][fixture]["joint_position"] - data["pre"]["articulated"][fixture]["joint_position"]
    assert moved == pytest.approx(travel, abs=0.005 if fixture == "drawer" else 0.12)
    for name, o in data["post"]["objects"].items():
        assert o["position"] == pytest.approx(data["pre"]["objects"][name]["position"], abs=0.002), name


@pytest.mark.parametrize("target", [[0.47, 0.10]])
def test_push_example_pushes_the_wide_block_to_its_target(target, tmp_path, capsys):
    """The push example, given the object and target the prompt's parameters line gives, pushes the workshop's
    block (too wide to grasp) until its centre is within 2 cm of the target, in physics, and returns True."""
    code = main(["--home", str(tmp_path / "home"), "exec", str(EXAMPLES_DIR / "push.py"), "--scene", "workshop",
                 "--kwargs", json.dumps({"obj": "block", "target_xy": target}), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["ended"] == "returned" and data["returned"] is True, (data["error"], data["logs"])
    x, y, _ = data["post"]["objects"]["block"]["position"]
    assert abs(x - target[0]) < 0.02 and abs(y - target[1]) < 0.02


def _turned_block_layouts(count: int) -> list[tuple[int, list[float]]]:
    """Seeded workshop layouts whose block stands turned by more than 0.2 rad, each with a target 7 cm from the
    block's start along a table axis that is free (the layout's own geometry, no physics)."""
    from rvlab.agents.curriculum import geometry_problems
    from rvlab.goals.observe import seeded_observation

    out: list[tuple[int, list[float]]] = []
    for seed in range(1, 60):
        obs = seeded_observation("workshop", seed)
        block = obs["objects"]["block"]
        if abs(block["yaw"]) < 0.2:
            continue
        for dx, dy in ((0.0, 0.07), (0.07, 0.0), (0.0, -0.07), (-0.07, 0.0)):
            target = [round(block["position"][0] + dx, 4), round(block["position"][1] + dy, 4)]
            if not geometry_problems([{"check": "near_xy", "obj": "block", "xy": target, "tol": 0.02}], obs):
                out.append((seed, target))
                break
        if len(out) == count:
            return out
    return out


@pytest.mark.parametrize("seed, target", _turned_block_layouts(2))
def test_push_example_moves_a_turned_block_without_turning_it_aside(seed, target, tmp_path, capsys):
    """A block that stands turned is pushed by the face whose normal is nearest the push, the fingers flat along
    it: pushed across at the finger line's angle, its corner met first and it swung flush and slid 2-3 cm
    aside (seeded layouts, issue 31's re-verification)."""
    code = main(["--home", str(tmp_path / "home"), "exec", str(EXAMPLES_DIR / "push.py"), "--scene", "workshop",
                 "--seed", str(seed), "--kwargs", json.dumps({"obj": "block", "target_xy": target}), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["returned"] is True, (data["error"], data["logs"])
    x, y, _ = data["post"]["objects"]["block"]["position"]
    assert abs(x - target[0]) < 0.01 and abs(y - target[1]) < 0.01


@pytest.mark.parametrize("cube, angle", [("cube_green", -0.6)])
def test_turn_example_turns_a_cube_by_its_angle_where_it_stands(cube, angle, tmp_path, capsys):
    code = main(["--home", str(tmp_path / "home"), "exec", str(EXAMPLES_DIR / "turn.py"), "--scene", "workshop",
                 "--kwargs", json.dumps({"cube_name": cube, "angle": angle}), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["returned"] is True, (data["error"], data["logs"])
    pre, post = data["pre"]["objects"][cube], data["post"]["objects"][cube]
    assert post["yaw"] - pre["yaw"] == pytest.approx(angle, abs=0.1)
    assert post["position"][:2] == pytest.approx(pre["position"][:2], abs=0.01)


def test_several_cubes_example_accepts_two_and_three_element_targets(tmp_path, capsys):
    targets = [[0.4, 0.12], [0.48, 0.12, 0.025]]
    code = main(["--home", str(tmp_path / "home"), "exec", str(EXAMPLES_DIR / "line.py"), "--kwargs",
                 json.dumps({"cube_names": ["cube_red", "cube_green"], "targets": targets}), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["returned"] is True, data["error"]
    for name, target in zip(["cube_red", "cube_green"], targets):
        x, y, _ = data["post"]["objects"][name]["position"]
        assert abs(x - target[0]) < 0.01 and abs(y - target[1]) < 0.01


def test_steps_example_accepts_two_and_three_element_targets(tmp_path, capsys):
    """Small models write [x, y] for a cube on the table and [x, y, z] for one on top (the pyramid failed with an
    IndexError when the example indexed target[2] unconditionally)."""
    targets = [[0.39, 0.13], [0.39, 0.13, 0.075]]
    code = main(["--home", str(tmp_path / "home"), "exec", str(EXAMPLES_DIR / "steps.py"), "--kwargs",
                 json.dumps({"cube_names": ["cube_yellow", "cube_red"], "targets": targets}), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["returned"] is True, (data["error"], data["logs"])
    assert abs(data["post"]["objects"]["cube_red"]["position"][2] - 0.075) < 0.005


def test_composition_example_calls_the_learned_skill_once_and_runs_against_it(tmp_path, capsys):
    """The example shown when one learned skill does every sub-goal: rendered from that skill's signature, it
    passes static validation knowing the skill, and run in the sandbox against a library holding it (here the
    several-cubes example stored as a skill) it moves the cubes through that one call and returns True."""
    from rvlab.agents.planner import composition_example

    row = SkillInfo("place_cubes_at_targets", params={"cube_names": ["cube_red", "cube_green", "cube_blue"],
                                                      "targets": [[0.4, 0.1], [0.465, 0.1], [0.4325, 0.1, 0.075]]})
    code = composition_example(row)
    assert code is not None and code.count('skills.call("place_cubes_at_targets"') == 1
    assert "pick_and_place_cube" not in code
    assert validate_skill(code, known_objects=["cube_red", "cube_green", "cube_blue", "cube_yellow", "box"],
                          skills=[PICK_AND_PLACE, row]).problems == []
    home = str(tmp_path / "home")
    assert main(["--home", home, "skills", "add", str(EXAMPLES_DIR / "line.py"), "--no-verify"]) == 0
    example = tmp_path / "compose.py"
    example.write_text(code)
    capsys.readouterr()
    assert main(["--home", home, "exec", str(example), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ended"] == "returned" and data["returned"] is True, (data["error"], data["logs"])
    assert abs(data["post"]["objects"]["cube_blue"]["position"][2] - 0.075) < 0.005


def test_no_composition_example_for_a_skill_without_a_names_and_targets_signature():
    from rvlab.agents.planner import composition_example

    assert composition_example(PICK_AND_PLACE) is None


def test_steps_example_judges_a_cube_moved_twice_where_it_ends(tmp_path, capsys):
    """A swap parks one cube first: the example's check must judge it at its last target, not its parking spot."""
    names, targets = ["cube_red", "cube_blue", "cube_red"], [[0.5, 0.11, 0.025], [0.45, -0.2, 0.025], [0.45, 0.0, 0.025]]
    code = main(["--home", str(tmp_path / "home"), "exec", str(EXAMPLES_DIR / "steps.py"), "--kwargs",
                 json.dumps({"cube_names": names, "targets": targets}), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["returned"] is True, (data["error"], data["logs"])
    assert abs(data["post"]["objects"]["cube_red"]["position"][1] - 0.0) < 0.01
