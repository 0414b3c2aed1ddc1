"""Words derived piece by piece (rvlab.agents.words): a request cut where a clause ends in every request, each
piece the phrase rules read taken from them, only the others asked of the model, and the guard for the rest built
by rvlab from what every piece moves, never the model's."""

from __future__ import annotations

import json
import random
import re

from hypothesis import given, settings, strategies as st

from rvlab.agents.words import derive_words
from rvlab.goals.generate import draw_goal
from rvlab.goals.phrases.clauses import request_text, strong_pieces
from rvlab.goals.phrasing import clause, references
from rvlab.goals.predicates import REGISTRY
from test_agents_support import FakeLLM, scene, scripted_settings

OBS = scene()
JOINS = {"then": ", then ", "sentences": ". ", "semicolons": "; ", "and then": " and then "}


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from(sorted(JOINS)))
def test_strong_pieces_of_a_generated_request_are_its_clauses(seed, join):
    rng = random.Random(seed)
    goal = draw_goal(rng, blind_share=0.0)
    refs = {n: rng.choice(references(n, goal.observation)) for n in goal.observation["objects"]}
    parts = [clause(c, refs, rng)[0] for c in goal.checks if REGISTRY[c["check"]].goal]
    text = request_text(JOINS[join].join(parts))
    assert strong_pieces(text) == [request_text(p) for p in parts]


def test_a_list_or_a_bare_and_is_no_cut():
    assert strong_pieces("put cube_red, cube_blue and cube_green in the box") == [
        "put cube_red, cube_blue and cube_green in the box"]
    assert strong_pieces("move cube_red to (0.45, -0.2) and lift cube_blue by 3.5 cm") == [
        "move cube_red to (0.45, -0.2) and lift cube_blue by 3.5 cm"]


def _reply(*checks):
    return json.dumps({"checks": list(checks)})


def test_only_the_piece_the_rules_do_not_read_is_asked_and_the_guard_is_rvlabs():
    llm = FakeLLM({"words": [_reply({"check": "lifted", "obj": "cube_blue", "dz": "4 cm"},
                                    {"check": "unchanged", "except": ["cube_blue", "cube_yellow"], "tol": 0.01})]})
    result = derive_words("Put cube_red in the box. Then give the blue one a 4 cm hop", OBS, llm=llm,
                          settings=scripted_settings())
    assert len(llm.prompts) == 1
    assert "## Request from a person\ngive the blue one a 4 cm hop\n" in llm.prompts[0][1]
    checks = result.proposal.checks
    assert [c["check"] for c in checks] == ["in_box", "lifted", "unchanged"]
    assert checks[1]["dz"] == 0.04
    # the model's guard (which let cube_yellow move) is dropped; rvlab's keeps all but what the pieces move
    assert checks[2]["except"] == ["cube_red", "cube_blue"]
    assert result.proposal.description == "Put cube_red in the box. Then give the blue one a 4 cm hop"


def test_without_the_rules_each_piece_is_one_call():
    llm = FakeLLM({"words": [_reply({"check": "in_box", "obj": "cube_red", "tol": 0.01}),
                             _reply({"check": "on_top", "a": "cube_blue", "b": "cube_green", "tol": 0.01})]})
    result = derive_words("put cube_red in the box; then stack cube_blue on cube_green", OBS, llm=llm,
                          settings=scripted_settings(), rules=False)
    assert [p[1].split("## Request from a person\n")[1].split("\n")[0] for p in llm.prompts] == [
        "put cube_red in the box", "stack cube_blue on cube_green"]
    assert [(c["check"], c.get("obj") or c.get("a")) for c in result.proposal.checks] == [
        ("in_box", "cube_red"), ("on_top", "cube_blue"), ("unchanged", None)]
    assert result.proposal.checks[2]["except"] == ["cube_red", "cube_blue"]


def test_a_piece_that_only_keeps_is_a_part_of_the_goal():
    llm = FakeLLM({"words": [_reply({"check": "in_box", "obj": "cube_red", "tol": 0.01}),
                             _reply({"check": "unchanged", "objs": ["cube_blue"], "tol": 0.01})]})
    result = derive_words("put cube_red in the box. leave cube_blue alone", OBS, llm=llm,
                          settings=scripted_settings(), rules=False)
    assert len(llm.prompts) == 2 and result.proposal is not None
    assert [c["check"] for c in result.proposal.checks] == ["in_box", "unchanged"]
    assert result.proposal.checks[1]["except"] == ["cube_red"]  # the keep is held by the guard


def test_pieces_that_contradict_are_refused_with_the_solvers_reason():
    llm = FakeLLM({"words": [_reply({"check": "on_top", "a": "cube_blue", "b": "cube_red", "tol": 0.01})]})
    result = derive_words("stack cube_red on cube_blue, then swap them round somehow", OBS, llm=llm,
                          settings=scripted_settings())
    assert result.proposal is None and len(llm.prompts) == 1
    assert result.problems and "cannot hold together" in result.problems[0]


def test_a_piece_without_valid_checks_refuses_the_request_naming_the_piece():
    llm = FakeLLM({"words": [_reply({"check": "in_box", "obj": "cube_purple", "tol": 0.01})]})
    result = derive_words("put cube_red in the box. then do the purple thing", OBS, llm=llm,
                          settings=scripted_settings())
    assert result.proposal is None and len(llm.prompts) == 3  # the piece was re-asked as any request is
    assert all(p.startswith('in "do the purple thing": ') for p in result.problems)


def test_a_piece_may_use_a_spot_another_piece_clears():
    blue = OBS["objects"]["cube_blue"]["position"][:2]
    llm = FakeLLM({"words": [_reply({"check": "near_xy", "obj": "cube_red", "xy": blue, "tol": 0.01},
                                    {"check": "on_table", "obj": "cube_red", "tol": 0.01}),
                             _reply({"check": "in_box", "obj": "cube_blue", "tol": 0.01})]})
    result = derive_words("put cube_red where cube_blue is. then put cube_blue in the box", OBS, llm=llm,
                          settings=scripted_settings(), rules=False)
    assert len(llm.prompts) == 2, result.problems  # the first piece was not refused for cube_blue standing there
    assert [c["check"] for c in result.proposal.checks] == ["near_xy", "on_table", "in_box", "unchanged"]
    alone = FakeLLM({"words": [_reply({"check": "near_xy", "obj": "cube_red", "xy": blue, "tol": 0.01},
                                      {"check": "on_table", "obj": "cube_red", "tol": 0.01})]})
    kept = derive_words("put cube_red where cube_blue is", OBS, llm=alone, settings=scripted_settings(), rules=False)
    assert kept.proposal is None and len(alone.prompts) == 3  # a whole request: cube_blue stays, the spot is taken


def test_no_predicate_wording_is_cut():
    # every template a predicate says itself with stays one piece ("put {obj} next to {ref}" holds "next"), but
    # for the two steps a template says with ", then" ("put {obj} inside {container}, then shut it")
    for pred in REGISTRY.values():
        for templates in pred.phrasings.values():
            for template in templates:
                if ", then " in template:
                    continue
                text = request_text(re.sub(r"\{[^}]*\}", "cube_red", template))
                assert strong_pieces(text) == [text], template
    assert strong_pieces("put the yellow cube right next to the red one, next put cube_blue in the box") == [
        "put the yellow cube right next to the red one", "put cube_blue in the box"]


def test_a_piece_that_refers_back_is_asked_with_the_object_the_piece_before_named():
    llm = FakeLLM({"words": [_reply({"check": "lifted", "obj": "cube_red", "dz": "4 cm"})]})
    result = derive_words("Put cube_red in the box. Then give it a 4 cm hop", OBS, llm=llm,
                          settings=scripted_settings())
    assert "## Request from a person\ngive cube_red a 4 cm hop\n" in llm.prompts[0][1]
    assert [c["check"] for c in result.proposal.checks] == ["in_box", "lifted", "unchanged"]


def test_a_pronoun_after_an_object_of_its_own_piece_is_left_to_the_model_as_said():
    llm = FakeLLM({"words": [_reply({"check": "lifted", "obj": "cube_blue", "dz": "4 cm"})]})
    derive_words("Put cube_red in the box. Then give cube_blue a hop of 4 cm so it jumps", OBS, llm=llm,
                 settings=scripted_settings())
    assert "## Request from a person\ngive cube_blue a hop of 4 cm so it jumps\n" in llm.prompts[0][1]
