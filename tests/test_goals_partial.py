"""Partial plans: a goal that mixes checks only a skill achieves (a joint, a yaw, an inside's state) with
placement checks gets sub-goals for the placement part, an object put into a drawer or a lidded box gets a spot
inside it as it is when open, and the rest is named as the skill's. Proven on generated goals of the workshop
(rvlab.goals.generate.draw_fixture_goal), judged on the solver's predicted state."""

from __future__ import annotations

import random

import pytest

import rvlab.goals  # noqa: F401  registers every predicate
from rvlab.agents.decompose import decompose
from rvlab.goals.generate import draw_fixture_goal
from rvlab.goals.observe import seeded_observation
from rvlab.goals.plausible import collisions, unsupported
from rvlab.goals.predicates import REGISTRY, evaluate
from rvlab.goals.predicates_articulated import VOCABULARY
from rvlab.goals.skill_part import open_interior
from rvlab.goals.solver import solve
from rvlab.sim import reference_motions as rm
from rvlab.sim.manipulation import pick_and_place
from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.world import World


def _inside_open(check, predicted) -> bool:
    """The object stands inside the container's interior as the predicted state has it (open)."""
    return evaluate({**check, "state": "any"}, predicted, predicted).passed


@pytest.mark.parametrize("seed", range(4))
def test_generated_mixed_goals_get_the_placement_part_planned(seed):
    rng = random.Random(seed)
    partial = 0
    for _ in range(40):
        draw = draw_fixture_goal(rng)
        sol = solve(draw.checks, draw.observation)
        skill = [k for k, c in enumerate(draw.checks) if REGISTRY[c["check"]].vocabulary == VOCABULARY]
        assert skill, draw.to_dict()
        if sol.status == "left_to_skill":  # no placement found (the witness may stand where the solver keeps
            assert set(skill) <= set(sol.left), draw.to_dict()  # finger room): the skill's part is still named
            continue
        assert sol.status == "partial", draw.to_dict()
        partial += 1
        assert set(sol.left) == set(skill) and len(sol.notes) == len(skill)
        post = sol.predicted
        failed = [c for k, c in enumerate(draw.checks) if k not in sol.left and not evaluate(c, draw.observation,
                                                                                           post).passed]
        assert failed == [] and collisions(post) == [] and unsupported(post) == [], (draw.to_dict(), sol.to_dict())
        moved = {m.obj for m in sol.moves if m.kind != "park"}
        placed = {o for j, d in enumerate(draw.checks) if j not in sol.left or d["check"] == "in_container"
                  for o in REGISTRY[d["check"]].involved(d, draw.observation)}
        for k in skill:
            c = draw.checks[k]
            if c["check"] == "in_container":
                assert c["obj"] in moved and _inside_open(c, post), (draw.to_dict(), sol.to_dict())
                assert post["articulated"][c["container"]]["open_fraction"] == 1.0
            elif c.get("obj") in draw.observation["objects"] and c["obj"] not in placed:
                # a yaw leaves the position free: the object stays, unless recruited to carry another
                carries = unsupported({**post, "objects": {n: o for n, o in post["objects"].items() if n != c["obj"]}})
                assert c["obj"] not in moved or carries, (draw.to_dict(), sol.to_dict())
    assert partial >= 36  # the witnesses and the solver both keep clear of the fixtures' footprints


def test_a_drawer_spot_is_where_its_inside_slides_to():
    obs = seeded_observation("workshop", None)
    sol = solve([{"check": "in_container", "obj": "cube_red", "container": "drawer", "state": "closed"},
                 {"check": "is_closed", "obj": "drawer"}], obs)
    assert sol.status == "partial" and sol.left == [0, 1]
    drawer = obs["articulated"]["drawer"]
    (cx, cy, floor), _, _ = open_interior(obs, "drawer")
    closed = drawer["interior"]["center"]
    travel = drawer["limits"][1] - drawer["joint_position"]
    assert ((cx - closed[0]) ** 2 + (cy - closed[1]) ** 2) ** 0.5 == pytest.approx(travel, abs=1e-6)
    (move,) = sol.moves
    assert move.obj == "cube_red" and move.target == pytest.approx([cx, cy, floor + 0.025], abs=1e-3)
    # the joint's final state is the skill's, set after the object goes in: its note names that object
    assert "cube_red" in sol.notes[1] and "is_closed" in sol.notes[1]


def test_a_stack_inside_a_lidded_box_falls_out_of_the_same_levels():
    obs = seeded_observation("workshop", None)
    goal = [{"check": "in_container", "obj": "cube_red", "container": "chest", "state": "any"},
            {"check": "on_top", "a": "cube_blue", "b": "cube_red"}]
    sol = solve(goal, obs)
    assert sol.status == "partial" and sol.left == [0]
    assert [m.obj for m in sol.moves] == ["cube_red", "cube_blue"]
    assert evaluate(goal[1], obs, sol.predicted).passed and _inside_open(goal[0], sol.predicted)
    assert unsupported(sol.predicted) == [] and collisions(sol.predicted) == []


def test_decompose_words_the_placement_part_and_keeps_the_joint_checks_out_of_its_judging():
    obs = seeded_observation("workshop", None)
    checks = [{"check": "in_container", "obj": "cube_red", "container": "drawer", "state": "closed", "tol": 0.01},
              {"check": "is_closed", "obj": "drawer", "tol": 0.05},
              {"check": "near_xy", "obj": "cube_green", "xy": [0.42, 0.0], "tol": 0.01}]
    d = decompose(checks, obs)
    assert sorted(s.obj for s in d.subgoals) == ["cube_green", "cube_red"]
    assert all(0 not in s.checks and 1 not in s.checks for s in d.subgoals)
    assert [s.checks for s in d.subgoals if s.obj == "cube_green"] == [[2]]
    # the joint checks are no notes but joint moves: the drawer opened before the placements, closed after
    assert d.notes == [] and [(j.fixture, j.when, j.travel > 0) for j in d.joints] == \
        [("drawer", "before", True), ("drawer", "after", False)]


def test_the_partial_plan_runs_in_physics_with_the_reference_motions_doing_the_skills_part():
    """The solver's spot in the drawer, planned from the closed world's observation, is where the cube lands
    once the drawer is opened; the closing (the skill's part, here a reference motion) then completes the goal."""
    checks = [{"check": "in_container", "obj": "cube_green", "container": "drawer", "state": "closed"},
              {"check": "is_closed", "obj": "drawer"}]
    with World("workshop") as world:
        api = RobotAPI(world)
        pre = world.observation()
        sol = solve(checks, pre)
        assert sol.status == "partial" and [m.obj for m in sol.moves] == ["cube_green"]
        assert rm.open_drawer(api, "drawer").ok
        target = sol.moves[0].target
        assert pick_and_place(api, "cube_green", (target[0], target[1]), target[2]).placed
        opened = world.observation()
        assert evaluate({**checks[0], "state": "any"}, pre, opened).passed
        assert rm.close_drawer(api, "drawer").ok
        post = world.observation()
        assert all(evaluate(c, pre, post).passed for c in checks)
