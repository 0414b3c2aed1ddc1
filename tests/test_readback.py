"""Read-back (rvlab.goals.readback): a goal said in one sentence from each predicate's own words, and
`rvlab solve TEXT --dry-run` printing it with the resolved checks for relational and referring phrasings that
the phrase rules read, with no model call."""

from __future__ import annotations

import json

import pytest
from inprocess import run_rvlab

from rvlab.goals.observe import seeded_observation
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.readback import readback
from rvlab.goals.selectors import resolve


def test_the_issue_s_sentence():
    checks = [{"check": "between", "obj": "cube_blue", "a": "cube_red", "b": "cube_green"},
              {"check": "on_table", "obj": "cube_blue"}, {"check": "unchanged", "except": ["cube_blue"]}]
    assert readback(checks) == ("put cube_blue halfway between cube_red and cube_green on the table, "
                                "everything else stays")


@pytest.mark.parametrize("checks, sentence", [
    ([{"check": "offset", "obj": "a", "d": 0.1, "direction": "towards_robot"}], "move a 10 cm towards the robot"),
    ([{"check": "offset", "obj": "a", "d": 0.05, "direction": "left", "ref": "b"}], "put a 5 cm to the left of b"),
    ([{"check": "beside", "obj": "a", "ref": "b", "side": "right"}], "put a next to b on its right"),
    ([{"check": "stack", "objs": ["a", "b", "c"]}], "stack a, b and c into a tower, a at the bottom"),
    ([{"check": "in_box", "obj": "a"}, {"check": "unchanged", "except": ["a", "b"]}],
     "put a in the box, everything but a and b stays"),  # b is excepted but nothing moves it: said so
    ([{"check": "near_xy", "obj": "a", "xy": [0.5, 0.1]}, {"check": "unchanged", "objs": ["b"]}],
     "put a at (0.5, 0.1), b stays where it is"),
    ([{"check": "lifted", "obj": "a", "dz": 0.05}], "lift a by at least 5 cm"),
    ([{"check": "between", "obj": "a", "a": "b", "b": "c", "frac": 0.25}], "put a 25% of the way from b to c"),
    ([], "no checks: the critic alone judges"),
])
def test_goals_read_back_from_their_predicates_words(checks, sentence):
    assert readback(checks) == sentence


def test_every_predicate_says_itself_with_its_objects():
    """Each predicate class here has words of its own (not the fallback signature) that name its objects."""
    samples = {"at": {"obj": "a", "xyz": [0.5, 0, 0.1]}, "near_xy": {"obj": "a", "xy": [0.5, 0]},
               "on_top": {"a": "a", "b": "b"}, "in_box": {"obj": "a"}, "aligned": {"objs": ["a", "b"], "axis": "x"},
               "spacing": {"objs": ["a", "b"], "d": 0.1}, "order": {"objs": ["a", "b"], "axis": "y"},
               "unchanged": {"objs": ["a"]}, "lifted": {"obj": "a", "dz": 0.1}, "height_of": {"obj": "a", "z": 0.1},
               "on_table": {"obj": "a"}, "stack": {"objs": ["a", "b"]},
               "offset": {"obj": "a", "d": 0.1, "direction": "left"}, "between": {"obj": "a", "a": "b", "b": "c"},
               "beside": {"obj": "a", "ref": "b", "side": "left"}}
    assert set(samples) <= set(REGISTRY)
    for name, args in samples.items():
        from rvlab.goals.predicates import normalize

        check = normalize({"check": name, **args})[0]
        said = REGISTRY[name].words(check)
        assert "(" not in said.split(" ")[0] and "a" in said.replace(",", " ").split(), (name, said)


def _solve_dry(text: str, tmp_path) -> tuple[int, dict, str]:
    code, out, err = run_rvlab(["solve", text, "--dry-run", "--json", "--llm", "scripted", "--scene", "tabletop",
                                "--seed", "5", "--home", str(tmp_path / "home")])
    return code, json.loads(out), err


def test_dry_run_prints_the_read_back_and_resolved_checks_of_a_referring_relational_request(tmp_path):
    obs = seeded_observation("tabletop", 5)
    near = resolve({"select": "nearest", "to": "box", "kind": "cube"}, obs)
    code, report, err = _solve_dry("move the cube nearest to the box 10 cm closer to the robot", tmp_path)
    task = report["tasks"][0]
    assert code == 0 and task["checks_origin"] == "phrase_rules" and task["llm_calls"] == 0
    assert task["checks"][0] == {"check": "offset", "obj": near, "d": 0.1, "direction": "towards_robot",
                                 "tol": 0.01}
    assert task["readback"] == f"move {near} 10 cm towards the robot on the table, everything else stays"
    assert task["selected"] == [f"the cube nearest to the box = {near}"]  # the reference, shown resolved
    assert f"reads: {task['readback']}" in err and f"  the cube nearest to the box = {near}" in err.splitlines()


def test_dry_run_text_shows_the_sentence_under_the_checks(tmp_path):
    code, out, err = run_rvlab(["solve", "put cube_yellow to the left of cube_red", "--dry-run", "--llm",
                                "scripted", "--scene", "tabletop", "--seed", "5", "--home", str(tmp_path / "h")])
    lines = out.splitlines()
    assert code == 0 and "checks from the phrase rules: beside(obj=cube_yellow, ref=cube_red, side=left" in lines[0]
    assert lines[1] == "  reads: put cube_yellow next to cube_red on its left on the table, everything else stays"


def test_the_headless_log_reads_a_checked_proposal_back_on_the_next_line():
    from rvlab import events as ev
    from rvlab.headless import Progress

    proposal = {"name": "t", "difficulty": 2, "description": "words",
                "checks": [{"check": "beside", "obj": "cube_red", "ref": "cube_blue", "side": "left"}]}
    lines = Progress.describe(ev.ProposalReady(0, 0, proposal)).splitlines()
    assert lines == ["[task 1] proposed 't' (difficulty 2): words",
                     "[task 1] reads: put cube_red next to cube_blue on its left"]
    assert len(Progress.describe(ev.ProposalReady(0, 0, {**proposal, "checks": []})).splitlines()) == 1
