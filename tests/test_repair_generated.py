"""The repair of a small model's goal mistakes (rvlab.goals.repair), over generated goals: a drawn goal needs no
mend; the same goal with every `at` lowered to the table top is read as resting on the table at the same x, y
(near_xy + on_table, the at's tolerance), every other check kept as written, one note per mend, and the mended
goal passes on the drawn witness wherever the at's object rests on the table there. No LLM, no physics."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from rvlab.agents import curriculum as cur
from rvlab.goals.check import as_check
from rvlab.goals.generate import draw_goal
from rvlab.goals.geometry import resting_z
from rvlab.goals.observe import moved_to
from rvlab.goals.predicates import rest_places
from rvlab.goals.predicates import evaluate
from rvlab.goals.repair import TABLE_TOP_Z, repair_checks


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2**31), st.floats(min_value=-TABLE_TOP_Z, max_value=TABLE_TOP_Z))
def test_an_at_on_the_table_top_reads_as_resting_there_and_nothing_else_changes(seed, z):
    goal = draw_goal(random.Random(seed), blind_share=0.0)
    checks = [as_check(c).to_dict() for c in goal.checks]
    assert repair_checks(checks) == (checks, [])
    lowered = [{**c, "xyz": [*c["xyz"][:2], z]} if c["check"] == "at" else c for c in checks]
    mended, notes = repair_checks(lowered)
    expected, on_table = [], {c["obj"] for c in checks if c["check"] == "on_table"}
    for c in lowered:
        if c["check"] != "at":
            expected.append(c)
            continue
        expected.append({"check": "near_xy", "obj": c["obj"], "xy": c["xyz"][:2], "tol": c["tol"]})
        if c["obj"] not in on_table:
            expected.append({"check": "on_table", "obj": c["obj"], "tol": c["tol"]})
    assert mended == expected
    assert len(notes) == sum(1 for c in lowered if c["check"] == "at")
    final = moved_to(goal.observation, goal.witness or {})
    for c in (c for c in checks if c["check"] == "at"):
        o = final["objects"][c["obj"]]
        if abs(o["position"][2] - resting_z(o)) < 1e-6:  # it rests on the table in the witness
            mine = [m for m in mended if m.get("obj") == c["obj"] and m["check"] in ("near_xy", "on_table")]
            assert mine and all(evaluate(m, goal.observation, final).passed for m in mine)


def test_a_check_that_does_not_validate_is_kept_as_written_and_not_mended():
    bad = [{"check": "at", "obj": "cube_red", "xyz": [0.4, 0.1, 0.0], "tol": 0.02, "speed": "fast"}]
    assert repair_checks(bad) == (bad, [])


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2**31))
def test_a_guard_on_an_object_another_check_rests_elsewhere_is_dropped_by_the_repair_and_refused_as_given(seed):
    """The one reading of the boilerplate guard (`Check.rests_on_table`) serves both: the repair drops each
    on_table added for an object the drawn goal puts on an object, in the box or up, and the curriculum refuses
    each one in a goal given so."""
    goal = draw_goal(random.Random(seed), blind_share=0.0)
    checks = [as_check(c).to_dict() for c in goal.checks]
    extra = [{"check": "on_table", "obj": o, "tol": 0.01} for o in sorted(rest_places(checks))]
    mended, notes = repair_checks(checks + extra)
    assert mended == checks and len(notes) == len(extra)
    assert cur._contradictions(checks) == [] and len(cur._contradictions(checks + extra)) == len(extra)


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2**31))
def test_the_objects_to_keep_written_as_except_are_read_as_kept(seed):
    """A drawn goal with "leave K alone" written as `unchanged(except=K)` (K: objects the goal does not move):
    the repair reads it as `unchanged(objs=K)`, one note, the rest as written, and the mended goal passes on the
    drawn witness, which leaves K where it is. `except` naming a moved object is left as written."""
    goal = draw_goal(random.Random(seed), blind_share=0.0)
    checks = [as_check(c).to_dict() for c in goal.checks if c["check"] != "unchanged"]
    moved = {o for c in checks for o in as_check(c).moved_objects}
    kept = sorted(o for o in goal.observation["objects"] if o not in moved and o not in (goal.witness or {}))
    if not moved or not kept:
        return
    mended, notes = repair_checks(checks + [{"check": "unchanged", "except": kept, "tol": 0.01}])
    assert mended == checks + [{"check": "unchanged", "objs": kept, "tol": 0.01}] and len(notes) == 1
    final = moved_to(goal.observation, goal.witness or {})
    assert all(evaluate(m, goal.observation, final).passed for m in mended[len(checks):])
    usual = checks + [{"check": "unchanged", "except": sorted(moved), "tol": 0.01}]
    assert repair_checks(usual) == (usual, [])
