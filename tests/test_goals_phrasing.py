"""Generated phrasings (rvlab.goals.phrasing): deterministic per seed, naming only the scene's objects, every
object a goal moves said by its name, its colour and kind or a selector that picks it on the start scene, each
check said by its predicate's own templates, and the judge the drawn goal's checks themselves."""

from __future__ import annotations

import random
import re

from hypothesis import given, settings, strategies as st

from rvlab.goals.generate import FIXTURE_SCENES, SCENES, draw_fixture_goal, draw_goal
from rvlab.goals.generate_start_places import draw_start_place_goal
from rvlab.goals.observe import seeded_observation
from rvlab.goals.phrasing import MAX_CHARS, NOUNS, WAYS, phrase, phrasings, references, templates
from rvlab.goals.predicates import REGISTRY, moved_objects
from rvlab.goals.selectors import resolve

EVERY_NAME = sorted(({n for s in SCENES + FIXTURE_SCENES for n in seeded_observation(s, 0)["objects"]}
                     | {f for s in FIXTURE_SCENES for f in seeded_observation(s, 0).get("articulated") or {}})
                    - {w for nouns in NOUNS.values() for w in nouns}, key=len, reverse=True)
"""Every object and fixture name of every scene, longest first (so cube_red is not read inside another), but for
a name that is also a noun ('block': in a scene where it is a name, the phrasings never use it as a noun)."""


def _goal(rng: random.Random, fixtures: bool):
    return draw_fixture_goal(rng) if fixtures else draw_goal(rng, blind_share=0.0)


def _names_in(text: str) -> set[str]:
    found, rest = set(), text
    for n in EVERY_NAME:
        if re.search(rf"\b{re.escape(n)}\b", rest):
            found.add(n)
            rest = re.sub(rf"\b{re.escape(n)}\b", " ", rest)
    return found


def test_the_phrasings_of_a_seed_are_the_same_every_time_and_another_seed_gives_others():
    def run(seed: int) -> list[tuple[str, list]]:
        rng = random.Random(seed)
        return [(p.text, p.intended) for i in range(6) for p in phrasings(_goal(rng, i % 3 == 0), rng, 3)]

    assert run(11) == run(11)
    assert [t for t, _ in run(11)] != [t for t, _ in run(12)]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.booleans())
def test_a_phrasing_names_only_its_scene_and_says_every_object_its_goal_moves(seed, fixtures):
    rng = random.Random(seed)
    goal = _goal(rng, fixtures)
    obs = goal.observation
    own = set(obs["objects"]) | set(obs.get("articulated") or {})
    for p in phrasings(goal, rng, 3):
        assert p.intended == goal.checks  # the judge is the drawn goal, never read back from the words
        assert len(p.text) <= MAX_CHARS
        assert _names_in(p.text) <= own, p.text
        for name in moved_objects(goal.checks):
            ref = p.references[name]
            assert ref.name == name and ref.text in p.text, (name, p.text)
        for name, ref in p.references.items():  # each way of saying an object picks that object alone
            if ref.how == "selector":
                assert resolve(ref.selector, obs) == name
            elif ref.how == "colour":
                colour, noun = ref.text.split()[1:]
                alike = [n for n, o in obs["objects"].items() if o["color"] == colour
                         and (o["shape"] == "cylinder") == (noun == "cylinder")]
                assert alike == [name], (ref.text, alike)
            else:
                assert ref.text == name


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.booleans())
def test_every_drawn_check_has_two_templates_of_its_own_predicate(seed, fixtures):
    """No check falls back to its read-back words, and none has one wording only: each predicate's templates say
    every argument it has (the tolerance apart), so the judge and the words are about the same goal."""
    goal = _goal(random.Random(seed), fixtures)
    for c in goal.checks:
        assert len(templates(REGISTRY[c["check"]], c)) >= 2, c


def test_everything_else_stays_and_on_the_table_are_said_or_left_implicit():
    rng = random.Random(3)
    rest, unsaid_kinds, ways = set(), set(), set()
    for i in range(80):  # half of them start-place goals, half of which keep all the rest
        goal = _goal(rng, False) if i % 2 else draw_start_place_goal(rng)
        for p in phrasings(goal, rng, 3):
            rest.add(p.rest_said)
            unsaid_kinds |= {p.intended[k]["check"] for k in p.unsaid}
            ways |= set(p.ways)
    assert {True, False, None} <= rest
    assert unsaid_kinds <= {"unchanged", "on_table"} and "on_table" in unsaid_kinds
    assert ways == set(WAYS)


def test_a_reference_by_selector_is_offered_only_where_the_scene_makes_it_unique():
    obs = seeded_observation("six_cubes", 4)
    for name in obs["objects"]:
        for ref in references(name, obs):
            if ref.how == "selector":
                assert resolve(ref.selector, obs) == name
    # the robot's nearest cube is some cube; every other cube has no "nearest to the robot" reference
    nearest = resolve({"select": "nearest", "to": "robot", "kind": "cube"}, obs)
    said = {n for n in obs["objects"] for r in references(n, obs) if r.text == "the cube nearest to the robot"}
    assert said == {nearest}


def test_a_goal_moving_one_object_can_be_said_in_one_clause():
    obs = seeded_observation("tabletop", 0)
    goal = [{"check": "in_box", "obj": "cube_red", "tol": 0.01},
            {"check": "unchanged", "except": ["cube_red"], "tol": 0.01}]
    texts = {phrase(goal, obs, random.Random(s)).text for s in range(40)}
    implicit = [t for t in texts if "box" in t and not re.search(r"else|rest|except|but", t)]
    assert implicit and all("cube_red" in t or "red" in t or "the " in t for t in implicit)


def test_the_nouns_said_are_nouns_the_phrase_rules_read_as_that_kind():
    from rvlab.goals.phrases.relational import KIND_WORDS
    from rvlab.goals.selectors import KINDS

    for shape, nouns in NOUNS.items():
        assert all(KINDS[KIND_WORDS[n]] == shape for n in nouns), shape
