"""The phrase rules read the predicates' own wordings (rvlab.goals.phrases.templates): generated goals said by
rvlab.goals.phrasing (the classes' templates filled with names, colours and kinds, referring phrases, units and
connectives) derive, with no model, checks whose predicted end state is what was meant, and never a wrong goal;
a wording with a word more or a word less is not read."""

from __future__ import annotations

import random

import pytest

from rvlab.bench.words import ALL_SCENES, run_words_bench
from rvlab.bench.words_judge import Derivation
from rvlab.goals.observe import seeded_observation
from rvlab.goals.phrases.requests import checks_from_request, resolve_objects
from rvlab.goals.phrasing import clause, references
from rvlab.goals.predicates import REGISTRY


def _rules_only(p, obs) -> Derivation:
    checks = checks_from_request(p.text, obs)
    return Derivation(checks or [], "rules" if checks else "none", [])


@pytest.mark.parametrize("seed", [11, 12])
def test_generated_phrasings_are_read_by_the_rules_as_meant_and_never_wrong(seed):
    result = run_words_bench(60, seed, ALL_SCENES, 2, _rules_only)
    overall = result["overall"]
    assert overall["wrong"] == 0, result["wrong_examples"][:3]
    assert overall["meant"] >= 0.9 * overall["n"], overall
    kinds = {k for k, v in result["by_kind"].items() if v["meant"]}
    assert {"order", "spacing", "aligned", "stack", "near_xy", "in_box"} <= kinds


def test_every_wording_of_a_check_reads_back_to_that_check():
    obs = seeded_observation("tabletop", None)
    refs = {n: r for n in obs["objects"] for r in references(n, obs)[:1]}
    checks = [{"check": "order", "objs": ["cube_red", "cube_blue"], "axis": "y", "min_gap": 0.04},
              {"check": "spacing", "objs": ["cube_red", "cube_green", "cube_blue"], "d": 0.08, "tol": 0.01,
               "axis": "x"},
              {"check": "aligned", "objs": ["cube_red", "cube_green"], "axis": "x", "tol": 0.01},
              {"check": "turned_by", "obj": "cube_red", "angle": 1.5708, "tol": 0.1},
              {"check": "between", "obj": "cube_red", "a": "cube_green", "b": "cube_blue", "frac": 0.5, "tol": 0.01}]
    for check in checks:
        said = set()
        for i in range(40):
            text, _ = clause(check, refs, random.Random(i))
            said.add(text)
        assert len(said) >= 2  # several wordings of each
        for text in said:
            read = checks_from_request(text, obs)
            assert read is not None and read[0] == {**check, **{k: v for k, v in read[0].items() if k not in check}}, \
                (text, read)
            assert read[0]["check"] == check["check"] and REGISTRY[check["check"]].name == check["check"]


@pytest.mark.parametrize("text", [
    "order cube_red and cube_green by increasing x quickly",  # a word more
    "order cube_red and cube_green by x",  # a word less
    "order cube_red and the cube by increasing x",  # an object that is no one object
    "space cube_red and cube_green apart along the x axis, in that order",  # no distance
])
def test_a_wording_not_said_whole_is_left_to_the_model(text):
    assert checks_from_request(text, seeded_observation("tabletop", None)) is None


def test_a_list_with_a_referring_phrase_or_names_of_two_kinds_is_every_object_said():
    obs = seeded_observation("cubes_and_cylinders", None)
    assert resolve_objects("cylinder_white and cube_blue", obs) == ["cylinder_white", "cube_blue"]
    assert resolve_objects("the green block and the white cylinder", obs) == ["cube_green", "cylinder_white"]
    assert resolve_objects("the white and black cylinders", obs) == ["cylinder_white", "cylinder_black"]
    leftmost = resolve_objects("the leftmost cylinder", obs)
    assert leftmost is not None and len(leftmost) == 1
    assert resolve_objects("cube_red and the leftmost cylinder", obs) == ["cube_red", *leftmost]
    assert resolve_objects("cube_red and the cylinder on the shelf", obs) is None


def test_a_request_of_more_connectives_than_a_person_types_is_left_to_the_model():
    """Every span between two connectives is read, so their number is bounded (clauses.MAX_CUTS): past it the
    request goes to the model whole, however readable each clause is."""
    from rvlab.goals.phrases.clauses import MAX_CUTS

    obs = seeded_observation("tabletop", None)
    few = ", ".join(["lift cube_red by at least 2 cm"] * 3)
    assert checks_from_request(few, obs) == [{"check": "lifted", "obj": "cube_red", "dz": 0.02}]
    assert checks_from_request(", ".join(["lift cube_red by at least 2 cm"] * (MAX_CUTS + 2)), obs) is None
