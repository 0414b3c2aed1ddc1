"""Points relative to objects that move: an offset from, a point between or a place beside references the same
goal moves too. The predicates declare a `RelativePoint`; the solver decides the references first and puts the
object where the relation holds from their final places. Proven on generated goals (rvlab.goals.generate) whose
relational checks name a moved reference, judged on the predicted state."""

from __future__ import annotations

import random

import pytest

import rvlab.goals  # noqa: F401  registers every predicate
from rvlab.goals.generate import draw_goal
from rvlab.goals.observe import seeded_observation
from rvlab.goals.plausible import collisions, unsupported
from rvlab.goals.predicates import evaluate
from rvlab.goals.predicates_relational import RelativePoint
from rvlab.goals.solver import Goal, solve

RELATIONAL = ("offset", "between", "beside")


def _moving_reference(draw) -> bool:
    """Does a relational check of the draw measure from an object its witness moves?"""
    for c in draw.checks:
        if c["check"] in RELATIONAL:
            refs = [c.get("ref"), c.get("a"), c.get("b")]
            if any(r in (draw.witness or {}) and r != c["obj"] for r in refs):
                return True
    return False


@pytest.mark.parametrize("seed", range(2))
def test_generated_goals_with_a_moving_reference_are_solved(seed):
    rng = random.Random(seed)
    seen = solved = 0
    while seen < 15:
        draw = draw_goal(rng, blind_share=0.0)
        if not _moving_reference(draw):
            continue
        seen += 1
        sol = solve(draw.checks, draw.observation)
        assert sol.status != "unsatisfiable", draw.to_dict()  # a witness exists
        if sol.status != "solved":
            continue
        solved += 1
        post = sol.predicted
        failed = [c for c in draw.checks if not evaluate(c, draw.observation, post).passed]
        assert failed == [] and collisions(post) == [] and unsupported(post) == [], (draw.to_dict(), sol.to_dict())
    assert solved >= 13  # the rest left to the skill (a search budget), never a silent failure


def test_a_reference_kept_in_place_gives_the_fixed_point_of_before():
    obs = seeded_observation("tabletop", 3)
    a, b = list(obs["objects"])[:2]
    check = {"check": "offset", "obj": b, "ref": a, "d": 0.1, "direction": "+y"}
    goal = Goal.parse([check, {"check": "unchanged", "objs": [a]}], obs)
    (rel,) = [c for c in goal.constraints if isinstance(c, RelativePoint)]
    assert rel.refs == (a,)
    sol = solve([check, {"check": "unchanged", "objs": [a]}], obs)
    assert sol.status == "solved" and evaluate(check, obs, sol.predicted).passed
    assert a not in sol.targets


def test_a_point_beside_a_moved_reference_follows_it():
    obs = seeded_observation("tabletop", 3)
    a, b = list(obs["objects"])[:2]
    checks = [{"check": "near_xy", "obj": a, "xy": [0.45, 0.15]},
              {"check": "beside", "obj": b, "ref": a, "side": "left"}]
    sol = solve(checks, obs)
    assert sol.status == "solved" and sol.targets[a][:2] == [0.45, 0.15]
    assert sol.targets[b][:2] == pytest.approx([0.45, 0.15 + 0.025 + 0.025 + 0.05], abs=1e-3)
    assert [m.obj for m in sol.moves] == [a, b]
