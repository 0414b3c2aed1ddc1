"""Relations carried through undecided objects (rvlab.goals.propagate) and the solver passes that use them.

Why: the candidates for one object read only its relations to decided partners, so whether the search found a
goal hung on the order its checks were written in (found by the words property test in CI: the same four checks
solved in one order and were left to the skill in another)."""

from __future__ import annotations

import random

from test_agents_support import scene

from rvlab.bench.words import ALL_SCENES, draw_judged_goal
from rvlab.goals.constraints import Aligned, FixedPoint, Offset, Ordered
from rvlab.goals.generate import draw_goal
from rvlab.goals.propagate import spans
from rvlab.goals.solver import solve
from rvlab.goals.state import Placement

OBS = scene((("a", "red", 0.6, 0.1), ("b", "blue", 0.45, 0.2), ("c", "green", 0.4, -0.2)), box=None)


def _decided_a(at: float = 0.6) -> Placement:
    return Placement(OBS, {"a": [at, 0.1, 0.025]})


def test_a_distance_along_x_through_an_aligned_object_fixes_the_far_object_on_the_one_side_with_room():
    # b shares a's x (a row along y); c is 8.8 cm from b along x: at 0.688 it would be past the table's kept
    # edge, so only 0.512 is left
    cons = [Aligned(0, ("a", "b"), "y", 0.01), Offset(1, "b", "c", 0.088, "x", 0.01)]
    found = spans(cons, _decided_a(), ["b", "c"])
    assert found is not None
    assert found["b"]["x"] == [(0.6, 0.6)]
    (lo, hi), = found["c"]["x"]
    assert abs(lo - 0.512) < 1e-9 and abs(hi - 0.512) < 1e-9
    assert "y" not in found["c"]  # nothing relates c's y to anything


def test_both_sides_stay_when_both_have_room():
    cons = [Aligned(0, ("a", "b"), "y", 0.01), Offset(1, "b", "c", 0.088, "x", 0.01)]
    found = spans(cons, _decided_a(0.5), ["b", "c"])
    assert sorted(round(lo, 6) for lo, _ in found["c"]["x"]) == [0.412, 0.588]


def test_an_order_bounds_the_objects_after_it_by_its_gap_and_margin():
    cons = [Ordered(0, "a", "b", "y", 0.05), Ordered(1, "b", "c", "y", 0.05)]
    found = spans(cons, _decided_a(), ["b", "c"])
    (blo, bhi), = found["b"]["y"]
    (clo, _), = found["c"]["y"]
    assert abs(blo - 0.16) < 1e-9 and abs(clo - 0.22) < 1e-9
    assert abs(bhi - (0.36 - 0.06)) < 1e-9  # c must still fit past b before the table's kept edge


def test_relations_no_spot_meets_give_none():
    cons = [Aligned(0, ("a", "b"), "y", 0.01), Offset(1, "b", "c", 0.088, "x", 0.01),
            FixedPoint(2, "c", 0.4, 0.0, None, 0.01)]
    assert spans(cons, _decided_a(), ["b", "c"]) is None


def test_the_goal_the_property_test_found_is_solved_in_every_order_of_its_checks():
    goal, _, _ = draw_judged_goal(random.Random(199868), ALL_SCENES, 0)
    checks = list(goal.checks)
    rng = random.Random(0)
    for _ in range(6):
        rng.shuffle(checks)
        assert solve(checks, goal.observation).status == "solved", checks


def test_generated_goals_are_solved_whatever_the_order_of_their_checks():
    """Each generated goal was drawn with a witness (a final state meeting it), so every one can be solved; on
    these draws three were left to the skill in some order of their checks before the relations were carried
    through undecided objects (two by an object decided on the table that another had to end below)."""
    rng = random.Random(0)
    for i in range(150):
        goal = draw_goal(rng, blind_share=0.0)
        assert solve(goal.checks, goal.observation).status == "solved", (i, goal.checks)
        for p in range(3):
            checks = list(goal.checks)
            random.Random(i * 7 + p).shuffle(checks)
            assert solve(checks, goal.observation).status == "solved", (i, checks)
