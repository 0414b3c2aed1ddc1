"""Yaw asks no final yaw meets together are refused before anything runs (issue 29, item 3): over generated
fixture layouts and pairs of yaw checks on one cube (a yaw modulo the cube's symmetry, a turn from its start),
the solver's `yaw_conflict` is judged against the checks themselves: a pair it calls a conflict has no final yaw
that passes both (a fine sweep of yaws, each evaluated by the checks), and a pair it lets through has one (or
would, with the tolerances a hair wider: the asks only touch). A refused goal is unsatisfiable with both checks
named, and makes no turn."""

from __future__ import annotations

import copy
import math
import random

from hypothesis import given, settings, strategies as st

from rvlab.agents.decompose import decompose
from rvlab.agents.ladder_fixtures import too_wide
from rvlab.goals.generate import draw_fixture_goal
from rvlab.goals.predicates import evaluate, normalize
from rvlab.goals.predicates_articulated import yaw_conflict
from rvlab.goals.solver import conflict, solve

SWEEP = [-math.pi + i * (2 * math.pi / 14_400) for i in range(14_400)]  # a fortieth of a degree apart


def _yaw_check(rng: random.Random, cube: str) -> dict:
    tol = round(rng.uniform(0.02, 0.3), 3)
    if rng.random() < 0.5:
        return normalize({"check": "yaw_is", "obj": cube, "yaw": round(rng.uniform(-3.1, 3.1), 3), "tol": tol})[0]
    return normalize({"check": "turned_by", "obj": cube, "angle": round(rng.uniform(-3.1, 3.1), 3), "tol": tol})[0]


def _passing_yaws(checks: list[dict], obs: dict, cube: str) -> list[float]:
    post = copy.deepcopy(obs)
    out = []
    for yaw in SWEEP:
        post["objects"][cube]["yaw"] = yaw
        if all(evaluate(c, obs, post).passed for c in checks):
            out.append(yaw)
    return out


def _case(seed: int) -> tuple[dict, str, list[dict]]:
    rng = random.Random(seed)
    obs = draw_fixture_goal(rng).observation
    cube = rng.choice(sorted(n for n, o in obs["objects"].items() if o["shape"] == "box" and not too_wide(o)))
    return obs, cube, [_yaw_check(rng, cube), _yaw_check(rng, cube)]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 100_000))
def test_a_pair_is_a_conflict_exactly_when_no_final_yaw_passes_both(seed):
    obs, cube, checks = _case(seed)
    found = yaw_conflict(checks, obs)
    passing = _passing_yaws(checks, obs, cube)
    if found is not None:
        assert found == (0, 1) and not passing, (checks, passing[:3])
    elif not passing:  # let through: the two asks touch, so a hair more tolerance meets both
        wider = [dict(c, tol=c["tol"] + 0.002) for c in checks]
        assert _passing_yaws(wider, obs, cube), checks


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 100_000))
def test_a_refused_pair_is_unsatisfiable_with_both_named_and_no_turn(seed):
    obs, cube, checks = _case(seed)
    if yaw_conflict(checks, obs) is None:
        assert solve(checks, obs).status != "unsatisfiable"
        return
    solution = solve(checks, obs)
    assert solution.status == "unsatisfiable" and solution.conflicts == [0, 1]
    assert conflict(checks, obs) is not None and conflict(checks, obs).checks == (0, 1)
    d = decompose(checks, obs)
    assert d.turns == [] and d.subgoals == [] and len(d.notes) == 1
    assert all(f"{c['check']}(obj={cube}" in d.notes[0] for c in checks)


def test_a_cube_turned_to_30_and_to_60_degrees_is_refused_and_to_30_and_120_is_not():
    obs, cube, _ = _case(1)
    at = lambda deg: normalize({"check": "yaw_is", "obj": cube, "yaw": math.radians(deg), "tol": 0.1})[0]  # noqa: E731
    assert yaw_conflict([at(30), at(60)], obs) == (0, 1)
    assert yaw_conflict([at(30), at(120)], obs) is None  # a quarter turn apart: the same for a cube
