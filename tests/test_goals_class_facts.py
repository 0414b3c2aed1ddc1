"""The facts a goal's readers ask of each check come from its predicate's class (issue 28: one place per fact),
and agree with what the same class declares to the solver: which objects a goal keeps in place (`keeps`, read
without a scene, against its `Kept` constraint read in one), where it puts objects to rest (`rests`, against its
`RestsOn`/`Inside`/`Raised` constraints), how a written point follows a layout's shift (`with_point_moved`), and
which predicates need the scene's box (`needs_box`). Checked over generated goals (rvlab.goals.generate)."""

from __future__ import annotations

import random

from hypothesis import HealthCheck, given, settings, strategies as st

from rvlab.agents.curriculum import geometry_problems
from rvlab.agents.scene_schema import check_schema
from rvlab.goals import vocabulary as ck
from rvlab.goals.check import as_check
from rvlab.goals.constraints import Inside, Kept, Raised, RestsOn
from rvlab.goals.generate import draw_goal
from rvlab.goals.observe import moved_to
from rvlab.goals.predicates import REGISTRY, evaluate, moved_objects, named_point, point_moved, rest_places

DRAWS = settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
REST_KIND = {RestsOn: "on", Raised: "up"}


def _constraints(checks, obs):
    return [k for i, c in enumerate(checks) for k in REGISTRY[c["check"]].constraints(c, obs, i)]


@DRAWS
@given(st.randoms(use_true_random=False))
def test_the_objects_a_goal_moves_are_its_moved_ones_less_those_its_kept_constraints_hold(rng):
    d = draw_goal(rng)
    kept = {o for k in _constraints(d.checks, d.observation) if isinstance(k, Kept) for o in k.objs}
    expected = [m for m in moved_objects(d.checks) if m not in kept]
    assert ck.moving_objects(d.checks) == expected
    assert ck.moving_objects([as_check(c) for c in d.checks]) == expected  # a typed check reads the same


@DRAWS
@given(st.randoms(use_true_random=False))
def test_where_a_goal_rests_each_object_is_what_its_constraints_declare(rng):
    d = draw_goal(rng)
    declared: dict[str, str] = {}
    for k in sorted(_constraints(d.checks, d.observation), key=lambda k: k.source):
        kind = "box" if isinstance(k, Inside) and k.container == "box" else REST_KIND.get(type(k))
        if kind is not None:
            declared.setdefault(k.obj, kind)
    assert {o: p.kind for o, p in rest_places(d.checks).items()} == declared


@DRAWS
@given(st.randoms(use_true_random=False), st.floats(-0.1, 0.1), st.floats(-0.1, 0.1))
def test_a_written_point_moved_with_its_object_still_passes_and_other_checks_stay_as_written(rng, dx, dy):
    d = draw_goal(rng)
    if d.witness is None:
        return
    post = moved_to(d.observation, d.witness)
    for c in d.checks:
        moved = point_moved(c, dx, dy)
        point = named_point(c)
        if point is None:
            assert moved == c
            continue
        again = named_point(moved)
        assert abs(again[0] - point[0] - dx) < 1e-6 and abs(again[1] - point[1] - dy) < 1e-6
        assert again[2:] == point[2:]  # the height stays as written
        shifted = moved_to(post, {c["obj"]: [post["objects"][c["obj"]]["position"][0] + dx,
                                             post["objects"][c["obj"]]["position"][1] + dy,
                                             post["objects"][c["obj"]]["position"][2]]})
        assert evaluate(c, d.observation, post).passed
        assert evaluate(moved, d.observation, shifted).passed, (c, moved)


def test_a_predicate_that_needs_the_box_is_neither_offered_nor_allowed_without_one():
    d = draw_goal(random.Random(3))
    assert d.observation.get("box")
    boxless = {**d.observation, "box": None}
    needing = {name for name, pred in REGISTRY.items() if pred.needs_box}
    assert needing == {"in_box"}
    offered = {s["properties"]["check"]["enum"][0] for s in check_schema(boxless)["anyOf"]}
    assert offered and not offered & needing
    assert needing <= {s["properties"]["check"]["enum"][0] for s in check_schema(d.observation)["anyOf"]}
    obj = next(iter(d.observation["objects"]))
    problems = geometry_problems([{"check": "in_box", "obj": obj, "tol": 0.01}], boxless)
    assert f"in_box({obj}): this scene has no box" in problems
    assert not any("no box" in p for p in geometry_problems([{"check": "in_box", "obj": obj, "tol": 0.01}],
                                                            d.observation))
