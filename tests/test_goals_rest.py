"""The one resting-height rule (rvlab.goals.geometry.resting_z, rvlab.goals.predicates.rest_places) and its users agree."""

from rvlab.agents.curriculum import geometry_problems
from rvlab.goals.geometry import resting_z, top_z
from rvlab.goals.predicates import RestPlace, rest_places
from rvlab.goals.predicates import evaluate
from rvlab.goals.repair import repair_checks

CUBE = {"position": [0.5, 0.0, 0.025], "size": [0.05, 0.05, 0.05], "yaw": 0.0, "shape": "box"}
TALL = {"position": [0.5, 0.2, 0.04], "size": [0.04, 0.04, 0.08], "yaw": 0.0, "shape": "cylinder"}


def _obs(**objects):
    return {"objects": objects, "holding": None, "box": None}


def test_resting_z_is_the_floor_plus_half_the_height():
    assert resting_z(CUBE) == 0.025
    assert resting_z(TALL, floor=0.05) == 0.05 + 0.04
    assert top_z(TALL) == 0.08


def test_on_table_passes_exactly_at_the_resting_height_of_each_object():
    for o in (CUBE, TALL):
        at_rest = _obs(thing={**o, "position": [0.5, 0.0, resting_z(o)]})
        raised = _obs(thing={**o, "position": [0.5, 0.0, resting_z(o) + 0.02]})
        check = {"check": "on_table", "obj": "thing"}
        assert evaluate(check, at_rest, at_rest).passed
        assert not evaluate(check, raised, raised).passed


def test_rest_places_names_the_first_check_that_puts_an_object_off_the_table():
    checks = [{"check": "stack", "objs": ["a", "b", "c"]}, {"check": "on_top", "a": "c", "b": "a"},
              {"check": "in_box", "obj": "d"}, {"check": "lifted", "obj": "e", "dz": 0.1},
              {"check": "near_xy", "obj": "f", "xy": [0.5, 0.1]}]
    places = rest_places(checks)
    assert places == {"b": RestPlace("on", "stack(objs=[a, b, c])"), "c": RestPlace("on", "stack(objs=[a, b, c])"),
                      "d": RestPlace("box", "in_box(obj=d)"), "e": RestPlace("up", "lifted(obj=e)")}


def test_repair_and_curriculum_read_the_same_rest_places():
    checks = [{"check": "on_top", "a": "cube_a", "b": "cube_b", "tol": 0.01},
              {"check": "on_table", "obj": "cube_a", "tol": 0.01}]
    mended, notes = repair_checks(checks)
    assert mended == checks[:1] and len(notes) == 1
    obs = _obs(cube_a=CUBE, cube_b={**CUBE, "position": [0.4, 0.1, 0.025]})
    problems = geometry_problems(checks, obs)
    assert len(problems) == 1 and "on_top(a=cube_a, b=cube_b)" in problems[0]


def test_a_target_below_the_resting_height_is_refused_with_that_height():
    obs = _obs(tall=TALL)
    low = [{"check": "at", "obj": "tall", "xyz": [0.5, 0.1, resting_z(TALL) - 0.01], "tol": 0.01}]
    ok = [{"check": "at", "obj": "tall", "xyz": [0.5, 0.1, resting_z(TALL)], "tol": 0.01}]
    assert any(f"{resting_z(TALL):.3f}" in p for p in geometry_problems(low, obs))
    assert geometry_problems(ok, obs) == []
