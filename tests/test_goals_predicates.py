"""The predicate registry (rvlab.goals.predicates): one registered class per predicate, each declaring the
constraint it puts on the final state as data, which objects it moves and involves, and evaluating to a named
result with measured numbers; the agents' table (rvlab.goals.vocabulary) is derived from it."""

from __future__ import annotations

import pytest

from rvlab.goals import vocabulary as ck
from rvlab.goals.constraints import (Aligned, AtHeight, FixedPoint, Inside, Kept, Offset, OnTable, Ordered, Raised,
                                     RestsOn)
from rvlab.goals.observe import seeded_observation
from rvlab.goals.predicates import REGISTRY, GoalPredicate, normalize

OBS = seeded_observation("tabletop", 7)
R, G, B, Y = "cube_red", "cube_green", "cube_blue", "cube_yellow"

DECLARED = [
    ({"check": "at", "obj": R, "xyz": [0.5, 0.1, 0.025]}, [FixedPoint(0, R, 0.5, 0.1, 0.025, 0.01)], [R]),
    ({"check": "near_xy", "obj": R, "xy": [0.5, 0.1]}, [FixedPoint(0, R, 0.5, 0.1, None, 0.01)], [R]),
    ({"check": "on_top", "a": R, "b": [G, B]}, [RestsOn(0, R, (G, B), 0.01)], [R]),
    ({"check": "in_box", "obj": R}, [Inside(0, R, "box", 0.01)], [R]),
    ({"check": "aligned", "objs": [R, G], "axis": "x"}, [Aligned(0, (R, G), "x", 0.01)], [R, G]),
    ({"check": "spacing", "objs": [R, G, B], "d": 0.1, "axis": "y"},
     [Offset(0, R, G, 0.1, "y", 0.01), Offset(0, G, B, 0.1, "y", 0.01)], [R, G, B]),
    ({"check": "order", "objs": [R, G, B], "axis": "z"},
     [Ordered(0, R, G, "z", 0.01), Ordered(0, G, B, "z", 0.01)], [R, G, B]),
    ({"check": "unchanged", "except": [R]}, [Kept(0, (G, B, Y), 0.01)], []),
    ({"check": "lifted", "obj": R, "dz": 0.04}, [Raised(0, R, 0.04)], [R]),
    ({"check": "height_of", "obj": R, "z": 0.075}, [AtHeight(0, R, 0.075, 0.01)], [R]),
    ({"check": "on_table", "obj": R}, [OnTable(0, R, 0.01)], []),
    ({"check": "stack", "objs": [R, G, B]},
     [OnTable(0, R, 0.01), RestsOn(0, G, (R,), 0.01), RestsOn(0, B, (G,), 0.01)], [R, G, B]),
]


def test_one_registered_class_per_predicate_and_the_agents_table_is_derived_from_it():
    relational = {"offset", "between", "beside"}  # declared in tests/test_goals_relational.py
    relational |= {"swap", "in_place_of", "closer_to", "further_from"}  # tests/test_goals_start_places.py
    relational |= {"joint_at", "is_open", "is_closed", "in_container", "yaw_is", "turned_by"}  # test_goals_articulated
    assert set(REGISTRY) == set(ck.PREDICATES) == {c["check"] for c, _, _ in DECLARED} | relational
    assert len({type(p) for p in REGISTRY.values()}) == len(REGISTRY)
    for name, pred in REGISTRY.items():
        assert isinstance(pred, GoalPredicate) and pred.name == name
        assert ck.PREDICATES[name].args == pred.args and ck.PREDICATES[name].doc == pred.doc
        assert ck.PREDICATES[name].fn is type(pred).measure
    assert ck.vocabulary_text().splitlines() == [f"- {p.signature()}: {p.doc}" for p in REGISTRY.values()
                                                 if p.name not in relational]


@pytest.mark.parametrize("check,constraints,moved", DECLARED, ids=[c["check"] for c, _, _ in DECLARED])
def test_each_predicate_declares_its_constraint_and_what_it_moves(check, constraints, moved):
    norm, problems = normalize(check, list(OBS["objects"]) + ["box"])
    assert problems == []
    pred = REGISTRY[norm["check"]]
    assert pred.constraints(norm, OBS, 0) == constraints
    assert pred.moved(norm) == moved
    assert set(moved) <= set(pred.involved(norm, OBS))


def test_evaluate_names_the_result_and_measures():
    post = {**OBS, "objects": {**OBS["objects"], R: {**OBS["objects"][R], "position": [0.5, 0.103, 0.025]}}}
    result = REGISTRY["near_xy"].evaluate(normalize({"check": "near_xy", "obj": R, "xy": [0.5, 0.1]})[0], OBS, post)
    assert result.name == "near_xy" and result.passed and result.measured["error"] == pytest.approx(0.003)
    lifted = REGISTRY["lifted"].evaluate({"check": "lifted", "obj": R, "dz": 0.01}, OBS, post)
    assert not lifted.passed and lifted.measured["dz"] == 0.0


def test_validation_belongs_to_the_predicate():
    assert normalize({"check": "on_top", "a": R, "b": R}, list(OBS["objects"]))[1] == [
        f"check on_top: an object cannot rest on itself ({R!r})"]
    assert normalize({"check": "unchanged"}, list(OBS["objects"]))[1] and \
        normalize({"check": "unchanged", "objs": [R]}, list(OBS["objects"]))[1] == []


def test_planning_margins_tighten_never_loosen():
    for check, _, _ in DECLARED:
        norm = normalize(check)[0]
        tight = REGISTRY[norm["check"]].tightened(norm)
        assert tight.get("tol", 0) <= norm.get("tol", 0)
        assert tight.get("min_gap", 0) >= norm.get("min_gap", 0) and tight.get("dz", 0) >= norm.get("dz", 0)
