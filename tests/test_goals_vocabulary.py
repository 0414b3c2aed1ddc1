"""The predicate vocabulary: each check passes and fails with the measured numbers, and bad checks say why."""

from __future__ import annotations

import pytest

from rvlab.goals import vocabulary as ck
from test_agents_support import cube, moved, scene, schema_errors

PRE = scene()


def ev(check, post, pre=PRE):
    return ck.evaluate(check, pre, post)


def test_at_reports_error_distance():
    post = moved(PRE, cube_red=[0.5, 0.1, 0.025])
    ok = ev({"check": "at", "obj": "cube_red", "xyz": [0.503, 0.1, 0.025]}, post)
    assert ok.passed and ok.measured["error"] == pytest.approx(0.003, abs=1e-4) and ok.measured["tol"] == 0.01
    bad = ev({"check": "at", "obj": "cube_red", "xyz": [0.5, 0.1, 0.1], "tol": 0.01}, post)
    assert not bad.passed and bad.measured["error"] == pytest.approx(0.075, abs=1e-4)
    assert "0.0750 m from target" in bad.detail


def test_near_xy_ignores_height():
    post = moved(PRE, cube_red=[0.5, 0.1, 0.3])
    assert ev({"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.105]}, post).passed
    r = ev({"check": "near_xy", "obj": "cube_red", "xy": [0.52, 0.1], "tol": 0.01}, post)
    assert not r.passed and r.measured["error"] == pytest.approx(0.02, abs=1e-4)


def test_on_top_simple_stack():
    post = moved(PRE, cube_red=[0.552, -0.099, 0.075])
    r = ev({"check": "on_top", "a": "cube_red", "b": "cube_green"}, post)
    assert r.passed, r.detail
    m = r.measured["supports"][0]
    assert m["z_gap"] == pytest.approx(0.05) and m["expected_gap"] == pytest.approx(0.05)
    assert m["dx"] == pytest.approx(0.002, abs=1e-4)


def test_on_top_fails_beside_or_floating_or_held():
    beside = moved(PRE, cube_red=[0.61, -0.1, 0.025])
    r = ev({"check": "on_top", "a": "cube_red", "b": "cube_green"}, beside)
    assert not r.passed and r.measured["supports"][0]["z_gap"] == pytest.approx(0.0)
    off = moved(PRE, cube_red=[0.61, -0.1, 0.075])  # right height, footprints do not overlap
    r = ev({"check": "on_top", "a": "cube_red", "b": "cube_green"}, off)
    assert not r.passed and r.measured["supports"][0]["overlap_x"] < 0
    held = moved(PRE, cube_red=[0.55, -0.1, 0.075])
    held["holding"] = "cube_red"
    r = ev({"check": "on_top", "a": "cube_red", "b": "cube_green"}, held)
    assert not r.passed and "still held" in r.detail


def test_on_top_across_two_base_cubes_of_a_pyramid():
    base = moved(PRE, cube_red=[0.5, -0.3, 0.025], cube_green=[0.565, -0.3, 0.025])
    post = moved(base, cube_blue=[0.5325, -0.3, 0.075])
    r = ev({"check": "on_top", "a": "cube_blue", "b": ["cube_red", "cube_green"]}, post, base)
    assert r.passed, r.detail
    assert [s["base"] for s in r.measured["supports"]] == ["cube_red", "cube_green"]
    assert all(s["overlap_x"] == pytest.approx(0.0175) for s in r.measured["supports"])
    slid = moved(base, cube_blue=[0.47, -0.3, 0.075])  # rests on red only
    assert not ev({"check": "on_top", "a": "cube_blue", "b": ["cube_red", "cube_green"]}, slid, base).passed


def test_in_box_uses_floor_centre_and_inner_size():
    inside = moved(PRE, cube_red=[0.52, 0.28, 0.031])
    r = ev({"check": "in_box", "obj": "cube_red"}, inside)
    assert r.passed and r.measured["dx"] == pytest.approx(0.02) and r.measured["z_above_floor"] == pytest.approx(0.025)
    assert r.measured["half_inner"] == [0.065, 0.065]
    outside = moved(PRE, cube_red=[0.58, 0.27, 0.025])
    r = ev({"check": "in_box", "obj": "cube_red"}, outside)
    assert not r.passed and r.measured["dx"] == pytest.approx(0.08)
    on_wall = moved(PRE, cube_red=[0.5, 0.27, 0.09])  # resting on the rim: above the wall top
    assert not ev({"check": "in_box", "obj": "cube_red"}, on_wall).passed
    no_box = scene(box=None)
    r = ev({"check": "in_box", "obj": "cube_red"}, no_box, no_box)
    assert not r.passed and "no box" in r.detail


def test_aligned_spacing_order():
    row = moved(PRE, cube_red=[0.40, -0.3, 0.025], cube_green=[0.48, -0.302, 0.025], cube_blue=[0.561, -0.3, 0.025])
    objs = ["cube_red", "cube_green", "cube_blue"]
    r = ev({"check": "aligned", "objs": objs, "axis": "x", "tol": 0.01}, row)
    assert r.passed and r.measured["max_deviation"] == pytest.approx(0.0013, abs=1e-4)
    assert not ev({"check": "aligned", "objs": objs, "axis": "y", "tol": 0.01}, row).passed
    r = ev({"check": "spacing", "objs": objs, "d": 0.08, "tol": 0.005, "axis": "x"}, row)
    assert r.passed and r.measured["distances"] == [0.08, 0.081]
    r = ev({"check": "spacing", "objs": objs, "d": 0.1, "tol": 0.005}, row)
    assert not r.passed and r.measured["max_error"] == pytest.approx(0.02, abs=1e-3)
    assert ev({"check": "order", "objs": objs, "axis": "x"}, row).passed
    r = ev({"check": "order", "objs": list(reversed(objs)), "axis": "x"}, row)
    assert not r.passed and r.measured["values"] == [0.561, 0.48, 0.4]


def test_unchanged_with_objs_or_except():
    post = moved(PRE, cube_red=[0.5, 0.1, 0.025], cube_blue=[0.452, 0.0, 0.025])
    r = ev({"check": "unchanged", "except": ["cube_red"], "tol": 0.01}, post)
    assert r.passed and r.measured["displacement"]["cube_blue"] == pytest.approx(0.002)
    assert set(r.measured["displacement"]) == {"cube_green", "cube_blue", "cube_yellow"}
    r = ev({"check": "unchanged", "objs": ["cube_red", "cube_green"]}, post)
    assert not r.passed and "cube_red by" in r.detail


def test_lifted_height_of_on_table_stack():
    up = moved(PRE, cube_red=[0.45, -0.2, 0.125])
    r = ev({"check": "lifted", "obj": "cube_red", "dz": 0.05}, up)
    assert r.passed and r.measured["dz"] == pytest.approx(0.1)
    assert not ev({"check": "lifted", "obj": "cube_green", "dz": 0.05}, up).passed
    assert ev({"check": "height_of", "obj": "cube_red", "z": 0.12}, up).passed
    r = ev({"check": "on_table", "obj": "cube_red"}, up)
    assert not r.passed and r.measured["expected"] == 0.025
    tower = moved(PRE, cube_green=[0.45, -0.2, 0.075], cube_blue=[0.451, -0.199, 0.125])
    r = ev({"check": "stack", "objs": ["cube_red", "cube_green", "cube_blue"]}, tower)
    assert r.passed, r.detail
    assert len(r.measured["levels"]) == 3
    assert not ev({"check": "stack", "objs": ["cube_green", "cube_red"]}, tower).passed


def test_yawed_footprint_is_wider():
    o = cube(0.5, 0.0, yaw=0.785398)
    hx, hy = ck.half_extents_xy(o)
    assert hx == pytest.approx(0.0354, abs=1e-3) and hy == pytest.approx(0.0354, abs=1e-3)


@pytest.mark.parametrize("check, message", [
    ({"check": "inside", "obj": "cube_red"}, "unknown check 'inside'; allowed: at, near_xy"),
    ({"check": "near_xy", "obj": "blue", "xy": [0.5, 0.1]}, "unknown object 'blue'; objects are cube_red"),
    ({"check": "near_xy", "obj": "cube_red"}, "missing argument 'xy'"),
    ({"check": "near_xy", "obj": "cube_red", "xy": [0.5]}, "list of 2 numbers"),
    ({"check": "near_xy", "obj": "cube_red", "xy": ["a", "b"]}, "list of 2 numbers"),
    ({"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "position": [1, 2]}, "unknown argument 'position'"),
    ({"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.06}, "out of range"),
    ({"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": "loose"}, "must be a number"),
    ({"check": "aligned", "objs": ["cube_red"], "axis": "x"}, "at least 2 objects"),
    ({"check": "aligned", "objs": ["cube_red", "cube_red"], "axis": "x"}, "twice"),
    ({"check": "aligned", "objs": ["cube_red", "cube_blue"], "axis": "diagonal"}, "one of x, y"),
    ({"check": "unchanged"}, "give 'objs'"),
    ({"check": "on_top", "a": "cube_red", "b": "cube_red"}, "rest on itself"),
    ({"check": "in_box", "obj": "box"}, "unknown object 'box'"),
    ("near_xy cube_red", "must be a JSON object"),
])
def test_invalid_checks_name_what_is_allowed(check, message):
    _, problems = ck.normalize_check(check, list(PRE["objects"]) + ["box"])
    assert any(message in p for p in problems), problems


def test_aliases_and_defaults():
    norm, problems = ck.normalize_check({"predicate": "near_xy", "object": "cube_red", "xy": [0.5, 0.1]},
                                        list(PRE["objects"]))
    assert problems == [] and norm == {"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01}


def test_evaluate_never_raises_on_bad_input():
    r = ck.evaluate({"check": "near_xy", "obj": "cube_gone", "xy": [0.5, 0.1]}, PRE, PRE)
    assert not r.passed and "not in the observation" in r.detail
    r = ck.evaluate({"check": "nope"}, PRE, PRE)
    assert not r.passed and r.detail.startswith("invalid check")
    assert ck.all_passed([]) is None


def test_schema_accepts_every_valid_check_and_rejects_unknown():
    samples = [{"check": "at", "obj": "a", "xyz": [0.5, 0, 0.1], "tol": 0.01}, {"check": "in_box", "obj": "a"},
               {"check": "on_top", "a": "a", "b": ["b", "c"]}, {"check": "unchanged", "except": ["a"]},
               {"check": "order", "objs": ["a", "b"], "axis": "z"}]
    for s in samples:
        assert schema_errors(s, ck.CHECK_SCHEMA) == [], s
    assert schema_errors({"check": "inside", "obj": "a"}, ck.CHECK_SCHEMA)
    assert set(ck.PREDICATES) >= {"at", "near_xy", "on_top", "in_box", "aligned", "spacing", "order", "unchanged",
                                  "lifted"}
    basic = [n for n, p in ck.PREDICATES.items() if ck.registry.REGISTRY[n].vocabulary == "basic"]
    assert len(ck.vocabulary_text().splitlines()) == len(basic) == len(ck.CHECK_SCHEMA["anyOf"])
    assert len(ck.vocabulary_text(("basic", "relational", "articulated")).splitlines()) == len(ck.PREDICATES)


def test_moved_objects():
    checks = [{"check": "on_top", "a": "x", "b": ["y", "z"]}, {"check": "near_xy", "obj": "y", "xy": [0, 0]},
              {"check": "unchanged", "except": ["x"]}]
    assert ck.moved_objects(checks) == ["x", "y"]


def test_object_names_written_as_words_resolve_to_the_one_scene_object():
    objects = ["cube_red", "cube_green", "cylinder_red", "box"]
    out, problems = ck.validate_checks([{"check": "on_top", "a": "green_cube", "b": "the red cube"},
                                        {"check": "stack", "objs": ["Cube_Green", "red cylinder"]}], objects)
    assert problems == [] and out[0]["a"] == "cube_green" and out[0]["b"] == "cube_red"
    assert out[1]["objs"] == ["cube_green", "cylinder_red"]
    _, problems = ck.validate_checks([{"check": "in_box", "obj": "red"}], objects)  # two red objects: not guessed
    assert "unknown object 'red'" in problems[0]


def test_identical_checks_are_kept_once_and_their_count_is_capped():
    objects = ["cube_red", "cube_blue"]
    same = {"check": "in_box", "obj": "cube_red"}
    alias = {"predicate": "in_box", "object": "cube_red", "tol": 0.01}  # the same check once normalised
    out, problems = ck.validate_checks([same] * 3000 + [alias, {"check": "in_box", "obj": "cube_blue"}], objects)
    assert problems == [] and [c["obj"] for c in out] == ["cube_red", "cube_blue"]
    distinct = [{"check": "near_xy", "obj": "cube_red", "xy": [0.3 + i / 10_000, 0.0]} for i in range(20_000)]
    out, problems = ck.validate_checks(distinct[:ck.MAX_CHECKS], objects)
    assert problems == [] and len(out) == ck.MAX_CHECKS
    out, problems = ck.validate_checks(distinct, objects)
    assert len(problems) == 1 and str(ck.MAX_CHECKS) in problems[0] and len(problems[0]) < 200


@pytest.mark.parametrize("check", [
    {"check": "in_box", "obj": "x" * 1_000_000},  # a 1 MB name
    {"check": "near_xy", "obj": "cube_red", "xy": [0.5] * 100_000},
    {"check": "in_box", "obj": "cube_red", "z" * 300_000: 1},
    {"check": "y" * 100_000},
    "z" * 100_000,
    {"check": "stack", "objs": ["cube_red"] * 100_000},
    {"check": "stack", "objs": [f"cube_{i}" for i in range(100_000)]},  # 100,000 unknown objects
])
def test_a_huge_value_in_a_check_makes_short_problems(check):
    _, problems = ck.validate_checks([check], ["cube_red", "cube_blue"])
    assert problems and len(problems) <= ck.MAX_PROBLEMS_PER_CHECK + 1
    assert sum(len(p) for p in problems) < 3_000
