"""Relational predicates (rvlab.goals.predicates_relational): rvlab computes the point an offset, a between or a
beside names, the constraint the solver places is that point, evaluation judges the final state, impossible
relational goals are refused by the solver's conflict, and a goal of each kind runs in real physics (the
solver's moves done by the seed skill in the sandbox) with its checks passing."""

from __future__ import annotations

import math
import re

import pytest
from hypothesis import given, settings, strategies as st

from rvlab.goals.candidates import relative_xy
from rvlab.goals.constraints import FixedPoint
from rvlab.goals.geometry import half_extents_xy
from rvlab.goals.observe import seeded_observation
from rvlab.goals.predicates import REGISTRY, normalize
from rvlab.goals.predicates_relational import DIRECTIONS, target_xy
from rvlab.goals.solver import conflict, solve

SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")
OBS = seeded_observation("tabletop", 7)
R, G, B, Y = "cube_red", "cube_green", "cube_blue", "cube_yellow"


def _xy(obs, name):
    return obs["objects"][name]["position"][:2]


def _moved(obs, name, xy):
    """The object set down at xy square to the axes, as the seed skill sets it down (target_yaw 0)."""
    objects = dict(obs["objects"])
    objects[name] = {**objects[name], "position": [xy[0], xy[1], objects[name]["position"][2]], "yaw": 0.0}
    return {**obs, "objects": objects}


def test_offset_from_its_own_start_is_a_fixed_point_from_the_start():
    check, problems = normalize({"check": "offset", "obj": R, "d": 0.1, "direction": "left"}, list(OBS["objects"]))
    assert problems == []
    x, y = _xy(OBS, R)
    assert REGISTRY["offset"].constraints(check, OBS, 3) == [FixedPoint(3, R, x, y + 0.1, None, 0.01)]


def test_towards_the_robot_points_at_the_base_and_between_is_the_midpoint():
    check = normalize({"check": "offset", "obj": R, "d": 0.1, "direction": "towards_robot"})[0]
    x, y = _xy(OBS, R)
    tx, ty = target_xy(check, OBS, OBS)
    assert math.hypot(tx, ty) == pytest.approx(math.hypot(x, y) - 0.1)
    assert tx * y == pytest.approx(ty * x)  # on the line through the base
    mid = target_xy(normalize({"check": "between", "obj": B, "a": R, "b": G})[0], OBS, OBS)
    assert mid == pytest.approx(((_xy(OBS, R)[0] + _xy(OBS, G)[0]) / 2, (_xy(OBS, R)[1] + _xy(OBS, G)[1]) / 2))


def test_beside_leaves_the_gap_between_the_sides():
    check = normalize({"check": "beside", "obj": B, "ref": R, "side": "right", "gap": 0.03})[0]
    tx, ty = target_xy(check, OBS, OBS)
    rx, ry = _xy(OBS, R)
    reach = half_extents_xy(OBS["objects"][B])[1] + half_extents_xy(OBS["objects"][R])[1]  # yaw counted
    assert (tx, ry - ty) == pytest.approx((rx, reach + 0.03), abs=1e-6)


@pytest.mark.parametrize("check, argument", [
    ({"check": "offset", "obj": R, "d": 0.1, "direction": "up"}, "direction"),
    ({"check": "offset", "obj": R, "d": 0.1, "direction": 7}, "direction"),
    ({"check": "offset", "obj": R, "d": 0.1, "direction": "left", "ref": R}, "ref"),
    ({"check": "between", "obj": R, "a": R, "b": G}, "a"),
    ({"check": "between", "obj": R, "a": G, "b": G}, "b"),
    ({"check": "between", "obj": R, "a": G, "b": B, "frac": 1.5}, "frac"),
    ({"check": "between", "obj": R, "a": G, "b": B, "frac": "half"}, "frac"),
    ({"check": "beside", "obj": R, "ref": R, "side": "left"}, "ref"),
    ({"check": "beside", "obj": R, "ref": G, "side": "up"}, "side"),
    ({"check": "offset", "obj": R, "d": 0.9, "direction": "left"}, "d"),
])
def test_bad_relational_checks_name_the_argument(check, argument):
    """One problem, and it names the predicate and the argument at fault (`check NAME: 'ARG' ...`)."""
    fixed, problems = normalize(check, list(OBS["objects"]))
    assert len(problems) == 1, problems
    named = re.match(r"check (\w+): '(\w+)'", problems[0])
    assert named is not None and named.groups() == (check["check"], argument), problems[0]


@st.composite
def relational_check(draw):
    scene = draw(st.sampled_from(SCENES))
    seed = draw(st.integers(0, 50))
    obs = seeded_observation(scene, seed)
    names = list(obs["objects"])
    obj, a, b = draw(st.permutations(names))[:3]
    kind = draw(st.sampled_from(("offset", "offset_ref", "between", "beside")))
    d = draw(st.floats(0.02, 0.3))
    direction = draw(st.sampled_from(DIRECTIONS))
    check = {"offset": {"check": "offset", "obj": obj, "d": d, "direction": direction},
             "offset_ref": {"check": "offset", "obj": obj, "d": d, "direction": direction, "ref": a},
             "between": {"check": "between", "obj": obj, "a": a, "b": b, "frac": draw(st.floats(0.1, 0.9))},
             "beside": {"check": "beside", "obj": obj, "ref": a, "side": direction}}[kind]
    return obs, normalize(check, names)[0]


@settings(max_examples=60, deadline=None)
@given(relational_check(), st.floats(0, 2 * math.pi))
def test_an_object_at_the_computed_point_passes_and_one_tol_and_more_away_fails(drawn, angle):
    obs, check = drawn
    pred = REGISTRY[check["check"]]
    tx, ty = target_xy(check, _moved(obs, check["obj"], obs["objects"][check["obj"]]["position"]), obs)
    (declared,) = pred.constraints(check, obs, 0)  # a fixed point, or one relative to references (at the start),
    # for the object set down square, however turned it starts
    at = {n: v["position"] for n, v in obs["objects"].items()}
    point = (declared.x, declared.y) if isinstance(declared, FixedPoint) else relative_xy(declared, at)
    assert point == pytest.approx((tx, ty), abs=1e-12) and (declared.obj, declared.tol) == (check["obj"], check["tol"])
    assert pred.evaluate(check, obs, _moved(obs, check["obj"], (tx, ty))).passed
    off = (tx + 1.5 * check["tol"] * math.cos(angle), ty + 1.5 * check["tol"] * math.sin(angle))
    result = pred.evaluate(check, obs, _moved(obs, check["obj"], off))
    assert not result.passed and result.measured["error"] == pytest.approx(1.5 * check["tol"], abs=1e-4)


def test_a_relational_goal_judges_the_reference_where_it_ends():
    check = normalize({"check": "offset", "obj": B, "d": 0.1, "direction": "+x", "ref": R})[0]
    post = _moved(OBS, R, (0.4, 0.2))
    post = _moved(post, B, (0.5, 0.2))
    assert REGISTRY["offset"].evaluate(check, OBS, post).passed


def test_between_two_objects_with_a_kept_third_on_the_spot_is_refused_by_the_solver():
    obs = seeded_observation("tabletop", 7)
    objects = dict(obs["objects"])
    mid = target_xy({"check": "between", "obj": B, "a": R, "b": G, "frac": 0.5}, obs, obs)
    objects[Y] = {**objects[Y], "position": [mid[0], mid[1], objects[Y]["position"][2]]}
    obs = {**obs, "objects": objects}
    checks = [{"check": "between", "obj": B, "a": R, "b": G}, {"check": "on_table", "obj": B},
              {"check": "unchanged", "except": [B]}]
    found = conflict(checks, obs)
    assert found is not None and 0 in found.checks and 2 in found.checks
    assert solve(checks, obs).status == "unsatisfiable"


def test_an_offset_of_an_object_kept_in_place_is_refused():
    checks = [{"check": "offset", "obj": R, "d": 0.1, "direction": "left"}, {"check": "unchanged", "objs": [R]}]
    found = conflict(checks, OBS)
    assert found is not None and set(found.checks) == {0, 1}


# ------------------------------------------------------------------------------------------- physics

PHYSICS = {  # kind -> (checks for a layout's names); the layout is the first seed the solver places it on
    "offset": lambda: [{"check": "offset", "obj": R, "d": 0.12, "direction": "left"}],
    "offset_ref": lambda: [{"check": "offset", "obj": B, "d": 0.12, "direction": "right", "ref": Y}],
    "between": lambda: [{"check": "between", "obj": B, "a": R, "b": Y}],
    "beside": lambda: [{"check": "beside", "obj": Y, "ref": R, "side": "left"}],
}


@pytest.fixture(scope="module")
def lab():
    from rvlab.bench.planner import GoalLab

    lab = GoalLab()
    yield lab
    lab.close()


@pytest.mark.parametrize("kind", list(PHYSICS))
def test_a_relational_goal_of_each_kind_runs_in_physics_and_its_checks_pass(lab, kind):
    from rvlab.bench.planner import execute_draw
    from rvlab.goals.generate import DrawnGoal

    goal = PHYSICS[kind]()
    obj = goal[0]["obj"]
    checks = goal + [{"check": "on_table", "obj": obj}, {"check": "unchanged", "except": [obj]}]
    seed = next(s for s in range(30) if solve(checks, seeded_observation("tabletop", s)).status == "solved")
    solution, executed = execute_draw(lab, DrawnGoal("tabletop", seed, {}, checks, None))
    assert solution.status == "solved" and solution.moves, solution.to_dict()
    assert executed is not None and executed.passed, ([r.detail for r in executed.results if not r.passed],
                                                      executed.logs)
    assert [r.name for r in executed.results][0] == goal[0]["check"]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 80), st.sampled_from(("offset", "between", "beside")))
def test_a_reference_the_goal_moves_into_the_box_is_not_refused(seed, kind):
    """The fixed point is the reference's start; a goal that also moves the reference is left to the skill
    (RelativePoint is not placed yet), never refused on that point."""
    obs = seeded_observation("tabletop", seed)
    rel = {"offset": {"check": "offset", "obj": B, "d": 0.12, "direction": "right", "ref": R},
           "between": {"check": "between", "obj": B, "a": R, "b": G},
           "beside": {"check": "beside", "obj": B, "ref": R, "side": "left"}}[kind]
    assert conflict([rel, {"check": "in_box", "obj": R}], obs) is None


@pytest.mark.parametrize("yaw", [0.0, 0.4, math.pi / 4])
def test_beside_a_kept_cube_is_solved_however_turned_the_mover_starts(yaw):
    # the point is planned for the footprint the mover has when set down (square, as the seed skill sets it),
    # so a turned start does not put the plan a few millimetres off the spot the check measures
    objects = {n: dict(o) for n, o in OBS["objects"].items()}
    objects[R]["yaw"] = yaw
    obs = {**OBS, "objects": objects}
    checks = [normalize({"check": "beside", "obj": R, "ref": G, "side": side}, list(objects))[0]
              for side in ("right",)]
    checks.append(normalize({"check": "unchanged", "except": [R]}, list(objects))[0])
    solution = solve(checks, obs)
    assert solution.status == "solved", solution.to_dict()
    assert all(REGISTRY[c["check"]].evaluate(c, obs, solution.predicted).passed for c in checks)
