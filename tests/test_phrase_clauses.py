"""rvlab.goals.phrases.clauses: a request of several clauses is read whole or left to the model. An object list
is no clause break, a clause no rule reads sends the whole request to the model, contradicting clauses are
refused whole, and the guards are built once for the whole request. Generated phrasings
(rvlab.goals.phrasing) of generated goals show it general: whatever the rules read of them is what was meant,
judged by the words bench's judge (rvlab.bench.words_judge) on the solver's predicted end state."""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from test_agents_support import scene

from rvlab.bench.words import ALL_SCENES, draw_judged_goal
from rvlab.bench.words_judge import judge
from rvlab.goals.phrases.clauses import cut_points, request_text
from rvlab.goals.phrases.requests import checks_from_request
from rvlab.goals.phrasing import phrasings

OBS = scene()  # cube_red, cube_green, cube_blue, cube_yellow and a box
TOL = 0.01


def kinds(text: str) -> list[tuple] | None:
    checks = checks_from_request(text, OBS)
    return None if checks is None else [(c["check"], c.get("obj") or c.get("objs") or c.get("a") or c.get("except"))
                                        for c in checks]


@pytest.mark.parametrize("text, meant", [
    ("put cube_red and cube_blue in the box", ["in_box cube_red", "in_box cube_blue"]),  # a list, not two clauses
    ("put cube_red, cube_blue and cube_green in the box", ["in_box cube_red", "in_box cube_blue", "in_box cube_green"]),
    ("stack cube_red, cube_blue and cube_green", ["stack cube_red,cube_blue,cube_green"]),
    ("put cube_red in the box and put cube_blue on cube_green", ["in_box cube_red", "on_top cube_blue"]),
    ("put cube_red in the box, then set cube_blue down on cube_green", ["in_box cube_red", "on_top cube_blue"]),
    ("put cube_red in the box; cube_blue goes into the box", ["in_box cube_red", "in_box cube_blue"]),
    ("put cube_red in the box. after that, lift cube_blue", ["in_box cube_red", "lifted cube_blue"]),
])
def test_clauses_are_cut_at_connectives_and_object_lists_are_not(text, meant):
    got = checks_from_request(text, OBS)
    assert got is not None, text
    said = [f"{c['check']} {','.join(c['objs']) if 'objs' in c else c.get('obj') or c.get('a')}" for c in got
            if c["check"] != "unchanged"]
    assert said == meant
    moved = [n for c in got if c["check"] != "unchanged" for n in (c.get("objs") or [c.get("obj") or c.get("a")])]
    assert got[-1] == {"check": "unchanged", "except": list(dict.fromkeys(moved)), "tol": TOL}  # one guard, built once


@pytest.mark.parametrize("text", [
    "put cube_red on cube_blue, then lift it",  # 'it' may be either object the first clause names
    "put cube_red in the box, then turn cube_blue and cube_green around",
    "put cube_red in the box and cube_blue",  # 'cube_blue' is no clause; and no list a rule holds with the box
    "move cube_red 5 cm to the left and lift it",  # a pronoun inside a piece is no object
    "put cube_red in the box, carefully",
    "put cube_red in the box, then put cube_red on cube_blue",  # one object in two places: refused whole
    "put cube_red in the box; move nothing except cube_blue",  # what may move is not what the request moves
    "leave cube_red alone and keep cube_blue where it is",  # nothing to do
])
def test_a_clause_no_rule_reads_or_a_contradiction_leaves_the_whole_request_to_the_model(text):
    assert checks_from_request(text, OBS) is None


@pytest.mark.parametrize("text,meant", [
    ("put cube_red in the box and then put cube_blue where it was",
     [{"check": "in_box", "obj": "cube_red"}, {"check": "in_place_of", "obj": "cube_blue", "ref": "cube_red"}]),
    ("move cube_red 5 cm to the left. then lift it by 3 cm",
     [{"check": "offset", "obj": "cube_red", "d": 0.05, "direction": "left"}, {"check": "lifted", "obj": "cube_red", "dz": 0.03}]),
    ("put the red cube in the box; put the green cube in its place",
     [{"check": "in_box", "obj": "cube_red"}, {"check": "in_place_of", "obj": "cube_green", "ref": "cube_red"}]),
])
def test_a_later_piece_that_refers_back_is_read_with_the_object_the_piece_before_named(text, meant):
    got = checks_from_request(text, OBS)
    assert got is not None, text
    said = [{k: v for k, v in c.items() if k != "tol"} for c in got if c["check"] not in ("unchanged", "on_table")]
    assert [{k: c[k] for k in m} for c, m in zip(said, meant)] == meant and len(said) == len(meant)


def test_a_pronoun_of_the_piece_itself_stays_its_own():
    got = checks_from_request("put cube_red in the box. then keep cube_blue where it is", OBS)
    assert got is not None
    assert {"check": "in_box", "obj": "cube_red", "tol": TOL} in got
    assert got[-1] == {"check": "unchanged", "except": ["cube_red"], "tol": TOL}


def test_a_spot_on_the_table_yields_to_a_clause_that_rests_the_object_elsewhere():
    assert kinds("move cube_red to 0.5, 0.1 and then lift cube_red by 10 cm") == [
        ("near_xy", "cube_red"), ("lifted", "cube_red"), ("unchanged", ["cube_red"])]
    assert kinds("move cube_red to 0.5, 0.1 and lift cube_blue") == [
        ("near_xy", "cube_red"), ("lifted", "cube_blue"), ("on_table", "cube_red"), ("unchanged", ["cube_red", "cube_blue"])]


def test_what_stays_said_in_words_is_the_one_guard():
    assert kinds("put cube_red on cube_blue and leave cube_green alone") == [
        ("on_top", "cube_red"), ("unchanged", ["cube_red"])]  # the guard holds cube_green already
    assert checks_from_request("lift cube_red and don't move cube_green", OBS)[1] == {
        "check": "unchanged", "objs": ["cube_green"], "tol": TOL}  # a lift keeps no rest: only what is said
    assert kinds("lift cube_red, everything else stays") == [("lifted", "cube_red"), ("unchanged", ["cube_red"])]
    # a tower built where its bottom stands: "everything but the top" is said, and kept as said
    assert kinds("stack cube_blue and cube_red into a tower, cube_blue at the bottom; everything but cube_red stays "
                 "where it is") == [("stack", ["cube_blue", "cube_red"]), ("unchanged", ["cube_red"])]


@pytest.mark.parametrize("text, order", [
    ("stack cube_red and cube_blue into a tower, cube_blue at the bottom", ["cube_blue", "cube_red"]),
    ("stack cube_red and cube_blue into a tower, cube_red at the bottom", ["cube_red", "cube_blue"]),
    ("pile cube_red, cube_blue and cube_green into a tower with cube_blue at the bottom and cube_red on top",
     ["cube_blue", "cube_green", "cube_red"]),
    ("build a tower of cube_green and cube_red, top first", ["cube_red", "cube_green"]),
    ("build a tower of the red cube and the green cube, bottom first", ["cube_red", "cube_green"]),
    ("stack cube_red, cube_blue and cube_green into a tower, cube_green at the bottom", None),  # two orders fit
    ("stack cube_red and cube_blue into a tower, cube_green at the bottom", None),  # not one of the tower's
])
def test_a_towers_order_words_pin_one_order_or_none(text, order):
    got = checks_from_request(text, OBS)
    assert (got[0]["objs"] if got else None) == order


@pytest.mark.parametrize("text, meant", [
    ("please put cube_red in the box", "put cube_red in the box"),
    ("Could you put cube_red in the box, please.", "put cube_red in the box"),
    ("I'd like you to put cube_red in the box, thanks!", "put cube_red in the box"),
    ("I want you to put cube_red in the box", "put cube_red in the box"),
    ("now can you put cube_red in the box", "put cube_red in the box"),
])
def test_polite_and_framing_words_are_dropped_before_the_rules_read(text, meant):
    assert request_text(text) == meant
    assert checks_from_request(text, OBS) == checks_from_request(meant, OBS) is not None


def test_a_decimal_point_is_no_cut_and_a_sentence_end_is():
    text = "put cube_red at 0.5, 0.1. lift cube_blue"
    cuts = {text[s:e] for s, e in cut_points(text)}
    assert ". " in cuts and ", " in cuts and "." not in cuts
    assert kinds(text) == [("near_xy", "cube_red"), ("lifted", "cube_blue"), ("on_table", "cube_red"),
                           ("unchanged", ["cube_red", "cube_blue"])]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6), st.sampled_from((2, 3, 0)))
def test_every_generated_phrasing_the_rules_read_is_judged_meant(seed, max_checks):
    """Generated goals said the ways rvlab.goals.phrasing says them (several clauses, drawn connectives, polite
    words, references by name, colour or selector): a phrasing the rules read is never a wrong goal."""
    rng = random.Random(seed)
    goal, left, _ = draw_judged_goal(rng, ALL_SCENES, max_checks)
    for p in phrasings(goal, random.Random(seed), 3):
        derived = checks_from_request(p.text, goal.observation)
        if derived is not None:
            outcome = judge(p.intended, derived, goal.observation, left)
            assert outcome.outcome == "meant", (p.text, p.intended, derived, outcome)


def test_the_rules_read_generated_phrasings_of_several_clauses():
    """Not a vacuous pass: on fixed draws of goals of two checks, the rules read a share of the phrasings, many
    of them of more than one clause (the rules read none before clause composition)."""
    read = several = total = 0
    for seed in range(40):
        rng = random.Random(seed)
        goal, left, _ = draw_judged_goal(rng, ALL_SCENES, 2)
        for p in phrasings(goal, random.Random(seed), 2):
            total += 1
            derived = checks_from_request(p.text, goal.observation)
            if derived is not None:
                read += 1
                several += len([c for c in p.intended if c["check"] != "unchanged"]) > 1
                assert judge(p.intended, derived, goal.observation, left).outcome == "meant", p.text
    assert read >= total // 10 and several >= 3, (read, several, total)
