"""The goal solver is general: random goals drawn on random seeded layouts of all three scenes
(rvlab.goals.generate) are either solved, with every check passing on the solver's predicted final state, or
declared unsatisfiable, and then an independent brute force finds no placement either (on the goals that move
one object). A goal drawn with a witness (a reachable final state meeting all its checks) is never declared
unsatisfiable. Plus the issue's two probes, and what the solver returns for hand-made impossible goals.
"""

from __future__ import annotations

import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from goals_support import brute_force, passes
from rvlab.goals.plausible import collisions, unsupported
from rvlab.goals.constraints import Kept
from rvlab.goals.generate_start_places import KINDS as START_PLACES
from rvlab.goals.generate import SCENES, draw_goal
from rvlab.goals.observe import seeded_observation
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.solver import Goal, solve
from rvlab.goals.table import WORKSPACE_X, WORKSPACE_Y, free_spots


def _free_objects(checks, obs) -> list[str]:
    goal = Goal.parse(checks, obs)
    kept = {o for c in goal.constraints if isinstance(c, Kept) for o in c.objs}
    return list(dict.fromkeys(o for inv in goal.involved for o in inv if o not in kept))


def _assert_solution_sound(draw, solution) -> None:
    obs = draw.observation
    if solution.status == "solved":
        assert passes(draw.checks, obs, solution.predicted), (draw.to_dict(), solution.to_dict())
        assert collisions(solution.predicted) == [], (draw.to_dict(), solution.to_dict())
        assert unsupported(solution.predicted) == [], (draw.to_dict(), solution.to_dict())
        assert solution.notes == [], solution.notes  # the moves have a safe order
        finals = {m.obj: m.target for m in solution.moves}  # each object's last move ends at its target (a
        assert finals == solution.targets  # park is its last when it only makes way: no check names it)
        for target in solution.targets.values():
            assert WORKSPACE_X[0] <= target[0] <= WORKSPACE_X[1] and WORKSPACE_Y[0] <= target[1] <= WORKSPACE_Y[1]
        moved = set()
        for move in solution.moves:  # supports are where they end before anything is set on them
            assert all(s not in solution.targets or s in moved for s in move.supports), solution.to_dict()
            if move.kind != "park":
                moved.add(move.obj)
    elif solution.status == "unsatisfiable":
        assert draw.witness is None, ("a goal with a witness declared impossible", draw.to_dict(), solution.notes)
        assert solution.conflicts and all(0 <= k < len(draw.checks) for k in solution.conflicts)
        free = _free_objects(draw.checks, obs)
        if len(free) == 1:  # small: confirm by brute force that no placement was missed
            found = brute_force(draw.checks, obs, free[0], step=0.01)
            assert found is None, ("declared impossible, but this placement passes", free[0], found,
                                   draw.to_dict(), solution.notes)
    else:
        assert solution.status == "left_to_skill", solution.to_dict()
        assert solution.left and solution.notes


# 100 draws here beside the 400 of the coverage test below; `rvlab bench planner --draws 2000` holds the large numbers
@settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.randoms(use_true_random=False))
def test_drawn_goals_are_solved_on_the_predicted_state_or_proven_impossible(rng):
    draw = draw_goal(rng)
    assert 2 <= len(draw.checks) <= 6 and 1 <= len(draw.movers) <= 4
    _assert_solution_sound(draw, solve(draw.checks, draw.observation))


def test_the_generator_covers_every_predicate_scene_and_size_and_the_solver_solves_witness_goals():
    rng = random.Random(2026)
    draws = [draw_goal(rng) for _ in range(400)]
    # the joint, inside and yaw predicates are no placement (left to the skill): tests/test_goals_articulated.py;
    # the start-place ones have a generator of their own: tests/test_goals_start_places.py
    assert {c["check"] for d in draws for c in d.checks} == {n for n, p in REGISTRY.items()
                                                            if p.vocabulary != "articulated"} - set(START_PLACES)
    assert {d.scene for d in draws} == set(SCENES)
    assert {len(d.movers) for d in draws} >= {1, 2, 3, 4}
    kept_relations = sum(1 for d in draws if any(
        len(set(c.get("objs") or []) & set(d.movers)) and set(c.get("objs") or []) - set(d.movers)
        for c in d.checks if c["check"] in ("order", "spacing", "aligned")))
    assert kept_relations > 20  # relations between moved and kept objects
    statuses = []
    for d in draws:
        solution = solve(d.checks, d.observation)
        _assert_solution_sound(d, solution)
        statuses.append((d.witness is not None, solution.status))
    witness = [s for w, s in statuses if w]
    assert witness.count("solved") / len(witness) >= 0.97
    assert any(s == "unsatisfiable" for w, s in statuses if not w)  # the blind draws do find impossible goals


def _probe(checks, scene="tabletop", seed=11):
    obs = seeded_observation(scene, seed)
    solution = solve(checks, obs)
    assert solution.status == "solved", solution.to_dict()
    assert passes(checks, obs, solution.predicted)
    return obs, solution


def test_probe_offset_beside_a_neighbour_without_aligned():
    """9 cm in front of the green cube along x, which stays: no `aligned`, so the other coordinate is free."""
    checks = [{"check": "spacing", "objs": ["cube_green", "cube_red"], "d": 0.09, "axis": "x"},
              {"check": "order", "objs": ["cube_green", "cube_red"], "axis": "x"},
              {"check": "unchanged", "objs": ["cube_green"]}]
    obs, solution = _probe(checks)
    assert list(solution.targets) == ["cube_red"]
    red, green = solution.targets["cube_red"], obs["objects"]["cube_green"]["position"]
    assert abs(red[0] - green[0] - 0.09) < 1e-6
    too_far = [dict(checks[0], objs=["cube_blue", "cube_red"]), dict(checks[1], objs=["cube_blue", "cube_red"]),
               {"check": "unchanged", "objs": ["cube_blue"]}]
    assert solve(too_far, obs).status == "left_to_skill"  # past the blue cube is off the reachable table


def test_probe_order_of_three_objects_with_no_spots():
    """Three objects in the reverse of their order along the axis now, and nothing else: every spot is chosen."""
    for scene, seed in (("tabletop", 11), ("six_cubes", 4), ("cubes_and_cylinders", 9)):
        obs = seeded_observation(scene, seed)
        for axis in ("x", "y"):
            i = "xy".index(axis)
            names = sorted(list(obs["objects"])[:3], key=lambda n: -obs["objects"][n]["position"][i])
            checks = [{"check": "order", "objs": names, "axis": axis, "min_gap": 0.05}]
            _, solution = _probe(checks, scene, seed)
            assert solution.targets  # not already met: something moved


def test_an_impossible_goal_names_the_checks_in_conflict():
    obs = seeded_observation("tabletop", 3)
    red = obs["objects"]["cube_red"]["position"]
    checks = [{"check": "unchanged", "objs": ["cube_red"]},
              {"check": "near_xy", "obj": "cube_green", "xy": [0.6, 0.2]},
              {"check": "order", "objs": ["cube_green", "cube_red"], "axis": "x", "min_gap": 0.7 - red[0]},
              {"check": "on_table", "obj": "cube_blue"}]
    solution = solve(checks, obs)
    assert solution.status == "unsatisfiable"
    assert solution.conflicts == [0, 1, 2]  # the guard on the blue cube is no part of it
    assert brute_force(checks, obs, "cube_green") is None


def test_a_row_too_tight_for_two_objects_is_impossible_and_a_stacked_spot_is_not():
    obs = seeded_observation("six_cubes", 8)
    tight = [{"check": "spacing", "objs": ["cube_red", "cube_green"], "d": 0.03, "axis": "x"},
             {"check": "aligned", "objs": ["cube_red", "cube_green"], "axis": "x"},
             {"check": "on_table", "obj": "cube_red"}, {"check": "on_table", "obj": "cube_green"}]
    assert solve(tight, obs).status == "unsatisfiable"
    spot = free_spots(obs, n=1)[0]
    same_spot = [{"check": "near_xy", "obj": "cube_red", "xy": spot}, {"check": "near_xy", "obj": "cube_green", "xy": spot}]
    solution = solve(same_spot, obs)  # any height: one on the other
    assert solution.status == "solved" and passes(same_spot, obs, solution.predicted)
    assert sorted(m.kind for m in solution.moves) == ["place", "stack_on"]


def test_objects_that_trade_places_go_through_a_parking_spot():
    obs = seeded_observation("tabletop", 5)
    red, green = (obs["objects"][n]["position"] for n in ("cube_red", "cube_green"))
    checks = [{"check": "near_xy", "obj": "cube_red", "xy": green[:2]},
              {"check": "near_xy", "obj": "cube_green", "xy": red[:2]},
              {"check": "on_table", "obj": "cube_red"}, {"check": "on_table", "obj": "cube_green"}]
    solution = solve(checks, obs)
    assert solution.status == "solved"
    assert [m.kind for m in solution.moves] == ["park", "place", "place"]
    assert passes(checks, obs, solution.predicted)


def test_a_lift_no_support_can_reach_is_left_to_the_skill():
    obs = seeded_observation("tabletop", 5)
    checks = [{"check": "lifted", "obj": "cube_red", "dz": 0.45}]
    solution = solve(checks, obs)
    assert solution.status == "left_to_skill" and solution.left == [0]


def test_impossible_draws_with_one_free_object_are_confirmed_by_brute_force():
    """Independent of the Hypothesis run's luck: the first six blind draws the solver declares impossible while
    they leave one object free, each searched by brute force (1 cm grid, every resting height) in vain."""
    rng = random.Random(77)
    confirmed = 0
    while confirmed < 6:
        draw = draw_goal(rng, blind_share=1.0)
        free = _free_objects(draw.checks, draw.observation)
        if len(free) != 1 or solve(draw.checks, draw.observation).status != "unsatisfiable":
            continue
        assert brute_force(draw.checks, draw.observation, free[0], step=0.01) is None, draw.to_dict()
        confirmed += 1
