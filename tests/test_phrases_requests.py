"""rvlab.goals.phrases.requests: typed requests to checks without an LLM. A list of objects is resolved whole or not at
all, goes only to a rule that holds a list, and a rule never drops part of a request (it is left to the LLM)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from test_agents_support import scene

from rvlab.goals.phrases.requests import checks_from_request, resolve_objects

OBS = scene()  # cube_red, cube_green, cube_blue, cube_yellow and a box
FOUR = ["cube_red", "cube_green", "cube_blue", "cube_yellow"]


def goals(text: str) -> list[tuple] | None:
    checks = checks_from_request(text, OBS)
    return None if checks is None else [(c["check"], c.get("obj") or c.get("objs") or c.get("a")) for c in checks]


@pytest.mark.parametrize("phrase, names", [
    ("cube_green and cube_blue", ["cube_green", "cube_blue"]),
    ("the red, green and yellow cubes", ["cube_red", "cube_green", "cube_yellow"]),
    ("all four cubes", FOUR), ("all the cubes", FOUR), ("every cube", FOUR),
    ("the blue cube", ["cube_blue"]),
    ("all three cubes", None),  # there are four: which three is a guess
    ("both cubes", None),
    ("cube_red and the purple cube", None),  # every part must resolve
    ("cube_red and cube_red", None),
    ("all four cubes at 0.5, 0.1", None),  # more than objects: not a list of objects
])
def test_a_list_of_objects_resolves_whole_or_not_at_all(phrase, names):
    assert resolve_objects(phrase, OBS) == names


def test_lists_go_to_rules_that_hold_every_object():
    assert goals("make a tower of all four cubes") == [("stack", FOUR)]  # every object in it: none kept
    assert goals("stack cube_red, cube_green and cube_blue") == [("stack", FOUR[:3]), ("unchanged", None)]
    assert goals("put cube_green and cube_blue into the box") == [
        ("in_box", "cube_green"), ("in_box", "cube_blue"), ("unchanged", None)]
    assert checks_from_request("put cube_green and cube_blue into the box", OBS)[-1]["except"] == [
        "cube_green", "cube_blue"]


@pytest.mark.parametrize("text", [
    "put cube_red and cube_blue on cube_green",  # two objects on one: no rule holds it
    "move cube_red and cube_blue to 0.5, 0.1",
    "lift the red and green cubes",
    "make a tower of all four cubes at 0.5, 0.1",  # the spot would be dropped
    "build a tower of three cubes",
])
def test_a_rule_never_narrows_or_drops_part_of_a_request(text):
    assert checks_from_request(text, OBS) is None


def test_the_recorded_free_text_phrasings_other_than_lists_still_go_to_the_llm():
    recorded = json.loads((Path(__file__).parent / "fixtures" / "replay" / "phrasings.expected.json").read_text())
    tasks = tomllib.loads(recorded["task_file"])["tasks"]
    handled = {t["name"] for t in tasks if checks_from_request(t["description"], OBS) is not None}
    assert handled == {"p01", "p02", "p03", "p10"}  # a tower of all four cubes, two cubes into the box, a swap, a between


@pytest.mark.parametrize("text, check", [
    ("set cube_red down on cube_blue", {"check": "on_top", "a": "cube_red", "b": "cube_blue", "tol": 0.01}),
    ("place the red cube down on top of the blue cube", {"check": "on_top", "a": "cube_red", "b": "cube_blue", "tol": 0.01}),
    ("put cube_red at x 0.63, y 0.05", {"check": "near_xy", "obj": "cube_red", "xy": [0.63, 0.05], "tol": 0.01}),
    ("place cube_red at the spot (0.5, -0.1)", {"check": "near_xy", "obj": "cube_red", "xy": [0.5, -0.1], "tol": 0.01}),
    ("cube_red goes to 0.5, 0.1", {"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01}),
    ("move cube_red so that its centre is at x 0.4, y 0.2, z 0.025",
     {"check": "at", "obj": "cube_red", "xyz": [0.4, 0.2, 0.025], "tol": 0.01}),
    ("the red cube goes in the box", {"check": "in_box", "obj": "cube_red", "tol": 0.01}),
    ("cube_red should end up inside the box", {"check": "in_box", "obj": "cube_red", "tol": 0.01}),
    ("raise cube_red at least 35 mm", {"check": "lifted", "obj": "cube_red", "dz": 0.035}),
    ("cube_red should end up at least 3.5 cm higher than it starts", {"check": "lifted", "obj": "cube_red", "dz": 0.035}),
    ("hold cube_red with its centre 7.5 cm above the table",
     {"check": "height_of", "obj": "cube_red", "z": 0.075, "tol": 0.01}),
    ("put cube_red 12 cm from cube_blue to the right",
     {"check": "offset", "obj": "cube_red", "d": 0.12, "direction": "right", "ref": "cube_blue", "tol": 0.01}),
    ("place cube_red 120 mm away from cube_blue, towards the robot",
     {"check": "offset", "obj": "cube_red", "d": 0.12, "direction": "towards_robot", "ref": "cube_blue", "tol": 0.01}),
    ("put cube_red next to cube_blue on the far side from the robot, 4 cm between them",
     {"check": "beside", "obj": "cube_red", "ref": "cube_blue", "side": "away_from_robot", "gap": 0.04, "tol": 0.01}),
    ("place cube_red beside cube_blue on its -y side",
     {"check": "beside", "obj": "cube_red", "ref": "cube_blue", "side": "-y", "gap": 0.05, "tol": 0.01}),
])
def test_the_forms_generated_phrasings_use_are_read_over_any_object_reference(text, check):
    got = checks_from_request(text, OBS)
    assert got is not None and got[0] == check, text
    spot = check["check"] in ("near_xy", "offset", "beside")  # a spot of the table: it rests there
    assert ({"check": "on_table", "obj": "cube_red", "tol": 0.01} in got) == spot


@pytest.mark.parametrize("text", [
    "put cube_red at x 0.63",  # half a point
    "set cube_red down on cube_red",
    "cube_red goes in the box and",
    "put cube_red next to cube_blue on its upper side",  # no side the beside predicate says
    "put cube_red 12 cm from cube_blue",  # no direction
])
def test_a_form_said_in_part_is_no_form(text):
    assert checks_from_request(text, OBS) is None
