"""An object too wide to grasp is pushed, never lifted (issue 31): the solver places it on the table only, a
written point is its tolerance's disc, an object no check names that stands where a target goes is set aside,
and where a drawer no check opens would slide is table like any other. Proven on generated push goals
(rvlab.goals.generate_push) and on the four findings of the workshop's default layout."""

from __future__ import annotations

import math
import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvlab.goals  # noqa: F401  registers every predicate
from rvlab.goals.generate_push import draw_push_goal
from rvlab.goals.geometry import OPEN_FINGERS, pushed_only
from rvlab.goals.observe import seeded_observation
from rvlab.goals.plausible import collisions, lifted_pushed, unsupported
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.solver import solve
from rvlab.goals.table import fixture_footprints


def _met(checks, obs, sol) -> bool:
    post = sol.predicted
    return all(REGISTRY[c["check"]].evaluate(c, obs, post).passed for c in checks) and \
        not collisions(post) and not unsupported(post) and not lifted_pushed(post)


def test_the_open_fingers_are_the_simulated_grippers():
    from rvlab.sim.panda import MAX_WIDTH

    assert OPEN_FINGERS == MAX_WIDTH


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_generated_push_goals_are_solved_with_the_pushed_object_on_the_table(seed):
    draw = draw_push_goal(random.Random(seed))
    assert draw.witness is not None and not lifted_pushed({**draw.observation, "objects": {
        n: {**o, "position": draw.witness.get(n, o["position"])} for n, o in draw.observation["objects"].items()}})
    sol = solve(draw.checks, draw.observation)
    assert sol.status in ("solved", "left_to_skill"), (draw.to_dict(), sol.notes)  # a witness: never refused
    if sol.status == "left_to_skill":
        assert sol.left and sol.notes, sol.to_dict()
        return
    assert _met(draw.checks, draw.observation, sol), (draw.to_dict(), sol.to_dict())
    for m in sol.moves:  # an object no check names moves only out of the way
        named = {o for c in draw.checks for o in REGISTRY[c["check"]].involved(c, draw.observation)}
        assert m.obj in named or m.kind == "park", (draw.to_dict(), sol.to_dict())


def test_nearly_every_generated_push_goal_is_solved():
    rng = random.Random(31)
    draws = [draw_push_goal(rng) for _ in range(150)]
    solved = [d for d in draws if solve(d.checks, d.observation).status == "solved"]
    assert len(solved) >= 0.97 * len(draws)  # before issue 31's fix: 55% of them (rvlab bench planner)


def _workshop():
    obs = seeded_observation("workshop", None)
    assert pushed_only(obs["objects"]["block"]) and obs["objects"]["block"]["position"][:2] == [0.42, 0.1]
    return obs


def test_a_push_towards_the_robot_edge_of_the_workspace_is_planned():
    obs = _workshop()
    checks = [{"check": "near_xy", "obj": "block", "xy": [0.32, 0.10], "tol": 0.02}]
    sol = solve(checks, obs)
    assert sol.status == "solved" and _met(checks, obs, sol), sol.notes


def test_a_written_point_that_touches_a_neighbour_is_met_within_its_tolerance():
    obs = _workshop()
    checks = [{"check": "near_xy", "obj": "block", "xy": [0.42, 0.0], "tol": 0.02}]
    sol = solve(checks, obs)
    assert sol.status == "solved" and _met(checks, obs, sol), sol.notes
    x, y, _ = sol.targets["block"]
    assert math.hypot(x - 0.42, y - 0.0) <= 0.01 and set(sol.targets) == {"block"}  # the disc, no parking


def test_a_cube_may_stand_where_a_drawer_no_check_opens_would_slide():
    obs = _workshop()
    checks = [{"check": "near_xy", "obj": "cube_green", "xy": [0.42, -0.15], "tol": 0.01}]
    sol = solve(checks, obs)
    assert sol.status == "solved" and _met(checks, obs, sol), sol.notes
    # a goal that opens the drawer keeps its travel free: the spot is refused to the search there
    opened = checks + [{"check": "is_open", "obj": "drawer"}]
    assert solve(opened, obs).status == "left_to_skill"
    (swept,) = [r for r in fixture_footprints(obs) if r.label == "drawer"]
    assert swept.x - swept.hx < 0.42 + 0.025  # the spot lies in the drawer's travel


def test_a_pushed_object_is_never_set_on_another_the_one_in_the_way_is_set_aside():
    obs = _workshop()
    red = obs["objects"]["cube_red"]["position"]
    checks = [{"check": "near_xy", "obj": "block", "xy": red[:2], "tol": 0.01}]
    sol = solve(checks, obs)
    assert sol.status == "solved" and _met(checks, obs, sol), sol.to_dict()
    assert sol.targets["block"][2] == 0.025
    assert [(m.obj, m.kind) for m in sol.moves] == [("cube_red", "park"), ("block", "place")]
    # kept where it is, the cube leaves no room: not claimed solved
    kept = checks + [{"check": "unchanged", "objs": ["cube_red"], "tol": 0.01}]
    assert solve(kept, obs).status == "left_to_skill"
    on = solve([{"check": "on_top", "a": "block", "b": "cube_red"}], obs)
    assert on.status == "left_to_skill" and "can only be pushed" in on.notes[0]
