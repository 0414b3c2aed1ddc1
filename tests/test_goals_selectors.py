"""Selectors (rvlab.goals.selectors): an object named by a property of the start scene resolves to the object
that property measures (checked against an independent measurement on random layouts of every scene), a list
selector to every object it covers, and a selector that picks nothing or cannot decide is one line naming
it; a task given with selectors is prepared with the names resolved and shown."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given, settings, strategies as st

from rvlab.goals.observe import seeded_observation
from rvlab.goals.selectors import NoMatch, SelectorError, resolve, resolve_checks
from rvlab.tasks.given import check_problems, prepare
from rvlab.tasks.taskfile import TaskSpec

SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")


@st.composite
def layout(draw):
    scene = draw(st.sampled_from(SCENES))
    seed = draw(st.integers(0, 80))
    return scene, seed, seeded_observation(scene, seed)


def _point(obs, to):
    if to == "robot":
        return 0.0, 0.0
    p = obs["box"]["position"] if to == "box" else obs["objects"][to]["position"]
    return p[0], p[1]


@settings(max_examples=120, deadline=None)
@given(layout(), st.sampled_from(("nearest", "furthest")), st.sampled_from(("cube", "cylinder", "object")),
       st.data())
def test_nearest_and_furthest_pick_what_the_layout_measures(drawn, how, kind, data):
    _, _, obs = drawn
    to = data.draw(st.sampled_from(["robot", *(["box"] if obs.get("box") else []), *obs["objects"]]))
    shape = {"cube": "box", "cylinder": "cylinder", "object": None}[kind]
    pool = [n for n, o in obs["objects"].items() if (shape is None or o.get("shape", "box") == shape) and n != to]
    sel = {"select": how, "to": to, "kind": kind}
    if not pool:
        with pytest.raises(NoMatch):
            resolve(sel, obs)
        return
    tx, ty = _point(obs, to)
    dist = sorted(((math.hypot(obs["objects"][n]["position"][0] - tx, obs["objects"][n]["position"][1] - ty), n)
                   for n in pool), reverse=how == "furthest")
    if len(dist) > 1 and abs(dist[0][0] - dist[1][0]) < 0.005:
        with pytest.raises(NoMatch) as tie:
            resolve(sel, obs)
        assert {dist[0][1], dist[1][1]} <= set(tie.value.tied)  # the objects it cannot tell apart
        return
    assert resolve(sel, obs) == dist[0][1]


@settings(max_examples=80, deadline=None)
@given(layout(), st.data())
def test_leftmost_rightmost_and_colour_sets(drawn, data):
    _, _, obs = drawn
    ys = sorted((o["position"][1], n) for n, o in obs["objects"].items())
    assume(ys[-1][0] - ys[-2][0] > 0.005 and ys[1][0] - ys[0][0] > 0.005)
    assert resolve({"select": "leftmost"}, obs) == ys[-1][1]  # left is +y, the robot's view
    assert resolve({"select": "rightmost"}, obs) == ys[0][1]
    colour = data.draw(st.sampled_from(sorted({o["color"] for o in obs["objects"].values()})))
    assert resolve({"select": "all", "color": colour}, obs) == [n for n, o in obs["objects"].items()
                                                                 if o["color"] == colour]


def test_top_and_in_box_read_the_start_scene():
    obs = seeded_observation("tabletop", 3)
    objects = {n: dict(o) for n, o in obs["objects"].items()}
    red, green = objects["cube_red"], objects["cube_green"]
    green["position"] = [red["position"][0], red["position"][1], red["position"][2] + red["size"][2]]
    box = obs["box"]
    objects["cube_blue"]["position"] = [box["position"][0], box["position"][1], box["position"][2] + 0.025]
    scene = {**obs, "objects": objects}
    assert resolve({"select": "top"}, scene) == "cube_green"
    assert resolve({"select": "in_box"}, scene) == ["cube_blue"]
    with pytest.raises(NoMatch) as none:
        resolve({"select": "top"}, obs)  # nothing is stacked at the start
    assert none.value.tied == ()


@pytest.mark.parametrize("sel, field, value", [
    ({"select": "closest", "to": "box"}, "select", "closest"),
    ({"select": "nearest"}, "to", None),
    ({"select": "leftmost", "to": "box"}, "to", None),
    ({"select": "nearest", "to": "cube_gone"}, "to", "cube_gone"),
    ({"select": "all", "color": "purple"}, "color", "purple"),
    ({"select": "all", "kind": "sphere"}, "kind", "sphere"),
    ({"select": "all", "size": 3}, "size", "size"),
])
def test_a_bad_selector_is_one_line_naming_it(sel, field, value):
    with pytest.raises(SelectorError) as exc:
        resolve(sel, seeded_observation("tabletop", 3))
    assert not isinstance(exc.value, NoMatch)  # malformed here, whatever the layout
    assert exc.value.field == field and "\n" not in str(exc.value)
    if value is not None:  # the value at fault, quoted as given
        assert repr(value) in str(exc.value)


def test_selectors_in_checks_resolve_in_place_and_say_what_they_picked():
    obs = seeded_observation("tabletop", 5)
    near = resolve({"select": "nearest", "to": "box", "kind": "cube"}, obs)
    checks = [{"check": "in_box", "obj": {"select": "nearest", "to": "box", "kind": "cube"}},
              {"check": "stack", "objs": [{"select": "all", "color": "red"}, "cube_green"]},
              {"check": "unchanged", "objs": ["cube_yellow"]}]
    out, done, problems = resolve_checks(checks, obs)
    assert problems == [] and out[0]["obj"] == near and out[1]["objs"] == ["cube_red", "cube_green"]
    assert out[2] is checks[2]
    assert [r.where for r in done] == ["checks[0].obj", "checks[1].objs"] and done[0].names == near
    bad = resolve_checks([{"check": "in_box", "obj": {"select": "top"}}], obs)[2]
    assert bad == ["checks[0].obj: the object on top matches nothing in this scene"]


def test_a_given_task_is_prepared_with_its_selectors_resolved():
    obs = seeded_observation("tabletop", 5)
    near = resolve({"select": "nearest", "to": "robot", "kind": "cube"}, obs)
    spec = TaskSpec(name="near_in_box", description="the cube nearest the robot into the box",
                    checks=[{"check": "in_box", "obj": {"select": "nearest", "to": "robot", "kind": "cube"}}])
    given = prepare(spec, obs)
    assert given.proposal is not None and given.problems == []
    assert [dict(c) for c in given.proposal.checks][0]["obj"] == near
    assert given.selected == [f"checks[0].obj: the cube nearest to robot = {near}"]
    assert given.readback == f"put {near} in the box"
    refused = prepare(TaskSpec(name="top_in_box", description="x", checks=[
        {"check": "in_box", "obj": {"select": "top"}}]), obs)
    assert refused.proposal is None and refused.problems == ["checks[0].obj: the object on top matches nothing "
                                                             "in this scene"]


def test_task_file_checks_with_selectors_are_judged_on_their_layout_and_their_form_without_one():
    from rvlab.tasks.given import NO_LAYOUT

    top = [{"check": "in_box", "obj": {"select": "top"}}]
    assert check_problems(top, "tabletop", 5) == ["checks[0].obj: the object on top matches nothing in this scene"]
    assert check_problems(top, "tabletop", NO_LAYOUT) == []  # another layout may have one on top
    bad = [{"check": "in_box", "obj": {"select": "highest"}}]
    assert check_problems(bad, "tabletop", NO_LAYOUT)[0].startswith("checks[0].obj: selector 'highest'")
