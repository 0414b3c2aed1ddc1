"""Joint, inside and yaw predicates: judged on real observations, generated values either side of each
threshold, declared as left to the skill, and kept out of the prompts' basic vocabulary."""

import copy
import math

import pytest
from hypothesis import given, settings, strategies as st

import rvlab.goals  # noqa: F401  registers every predicate
from rvlab.goals import vocabulary as checks
from rvlab.goals.predicates import REGISTRY, evaluate
from rvlab.goals.predicates_articulated import VOCABULARY, vocabularies_for
from rvlab.goals.solver import solve
from rvlab.sim import reference_motions as rm
from rvlab.sim.manipulation import pick_and_place
from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.world import World

NEW = {"joint_at", "is_open", "is_closed", "in_container", "yaw_is", "turned_by"}


@pytest.fixture(scope="module")
def obs():
    with World("workshop") as world:
        return world.observation()


def test_the_new_predicates_are_registered_but_not_in_the_basic_prompt_vocabulary():
    assert {n for n, p in REGISTRY.items() if p.vocabulary == VOCABULARY} == NEW
    basic = checks.vocabulary_text()
    assert not any(f"- {n}(" in basic for n in NEW)
    schema_names = {s["properties"]["check"]["enum"][0] for s in checks.CHECK_SCHEMA["anyOf"]}
    assert not NEW & schema_names
    offered = checks.vocabulary_text(("basic", VOCABULARY))
    assert all(f"- {n}(" in offered for n in NEW)


def test_only_a_scene_with_fixtures_offers_the_articulated_vocabulary(obs):
    assert vocabularies_for(obs) == ("basic", VOCABULARY)
    with World("tabletop") as world:
        assert vocabularies_for(world.observation()) == ("basic",)


@settings(max_examples=60, deadline=None)
@given(q=st.floats(0.0, 0.1), threshold=st.floats(0.05, 1.0))
def test_open_and_closed_follow_the_joint(obs, q, threshold):
    post = copy.deepcopy(obs)
    post["articulated"]["drawer"].update(joint_position=q, open_fraction=q / 0.1)
    opened = evaluate({"check": "is_open", "obj": "drawer", "fraction": threshold}, obs, post)
    assert opened.passed == (q / 0.1 >= threshold)
    closed = evaluate({"check": "is_closed", "obj": "drawer"}, obs, post)
    assert closed.passed == (q / 0.1 <= 0.05)
    at = evaluate({"check": "joint_at", "obj": "drawer", "value": 0.05, "tol": 0.01}, obs, post)
    assert at.passed == (abs(q - 0.05) <= 0.01) and at.measured["joint_position"] == q


@settings(max_examples=80, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), target=st.floats(-math.pi, math.pi))
def test_a_cube_yaw_counts_modulo_a_quarter_turn_and_a_block_modulo_a_half(obs, yaw, target):
    post = copy.deepcopy(obs)
    post["objects"]["cube_red"]["yaw"] = yaw
    post["objects"]["block"]["yaw"] = yaw
    quarter = abs((yaw - target + math.pi / 4) % (math.pi / 2) - math.pi / 4)
    assert evaluate({"check": "yaw_is", "obj": "cube_red", "yaw": target}, obs, post).passed == (quarter <= 0.1)
    half = abs((yaw - target + math.pi / 2) % math.pi - math.pi / 2)
    rectangle = dict(post["objects"]["block"], size=[0.12, 0.1, 0.05])
    post["objects"]["block"] = rectangle
    assert evaluate({"check": "yaw_is", "obj": "block", "yaw": target}, obs, post).passed == (half <= 0.1)


def test_a_cylinder_has_no_yaw_to_ask_for():
    with World("cubes_and_cylinders") as world:
        o = world.observation()
    cyl = next(n for n, v in o["objects"].items() if v["shape"] == "cylinder")
    result = evaluate({"check": "yaw_is", "obj": cyl, "yaw": 0.0}, o, o)
    assert not result.passed and "every yaw" in result.detail


@settings(max_examples=40, deadline=None)
@given(extra=st.sampled_from([
    {"check": "near_xy", "obj": "cube_green", "xy": [0.45, 0.0]},
    {"check": "on_table", "obj": "cube_blue"},
    {"check": "unchanged", "objs": ["block"]},
]), new=st.sampled_from([
    {"check": "is_open", "obj": "drawer"}, {"check": "is_closed", "obj": "chest"},
    {"check": "in_container", "obj": "cube_red", "container": "drawer", "state": "closed"},
    {"check": "yaw_is", "obj": "cube_red", "yaw": 0.3}, {"check": "turned_by", "obj": "cube_blue", "angle": 1.0},
    {"check": "joint_at", "obj": "chest", "value": 1.0},
]), first=st.booleans())
def test_the_solver_leaves_every_such_check_to_the_skill_and_says_why(obs, extra, new, first):
    goal = [new, extra] if first else [extra, new]
    sol = solve(goal, obs)
    assert sol.status == "partial" and sol.left == [goal.index(new)]  # the placement part is planned
    assert len(sol.notes) == 1 and sol.notes[0].endswith("left to the skill") and new["check"] in sol.notes[0]


def test_a_cube_in_the_drawer_then_closed_is_judged_on_real_physics():
    with World("workshop") as world:
        api = RobotAPI(world)
        pre = world.observation()
        assert rm.open_drawer(api, "drawer").ok
        inner = world.observation()["articulated"]["drawer"]["interior"]["center"]
        out = pick_and_place(api, "cube_green", (inner[0] - 0.02, inner[1]), inner[2] + 0.025)
        assert out.placed
        opened = world.observation()
        assert evaluate({"check": "in_container", "obj": "cube_green", "container": "drawer", "state": "open"},
                        pre, opened).passed
        assert not evaluate({"check": "in_container", "obj": "cube_green", "container": "drawer", "state": "closed"},
                            pre, opened).passed
        assert rm.close_drawer(api, "drawer").ok
        post = world.observation()
        closed = evaluate({"check": "in_container", "obj": "cube_green", "container": "drawer", "state": "closed"},
                          pre, post)
        assert closed.passed, closed.detail
        assert not evaluate({"check": "in_container", "obj": "cube_red", "container": "drawer"}, pre, post).passed


def test_an_unknown_fixture_is_a_failed_check_naming_the_fixtures(obs):
    result = evaluate({"check": "is_open", "obj": "shelf"}, obs, obs)
    assert not result.passed and "they are drawer, chest" in result.detail
