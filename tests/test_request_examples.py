"""The request prompt's generated examples (rvlab.agents.request_examples, `loop.request_examples = similar`):
made by the goal generator, with objects no scene has, valid as written, chosen by likeness to the request."""

from __future__ import annotations

import json
import random
import re

from rvlab.agents import request_examples as rx
from rvlab.agents.curriculum import build_prompt
from rvlab.goals import vocabulary as ck
from rvlab.goals.generate import FIXTURE_SCENES, SCENES, draw_fixture_goal, draw_goal
from rvlab.goals.observe import seeded_observation
from rvlab.goals.phrasing import phrasings
from rvlab.goals.selectors import is_selector
from rvlab.sim.scene import load_scene

PLACEHOLDER = re.compile(r"\b(?:cube|cylinder)_[a-j]\b")


def _scene_names() -> set[str]:
    return {o.name for s in SCENES + FIXTURE_SCENES for o in load_scene(s).objects}


def test_the_bank_file_is_what_the_generator_makes():
    # the file keeps recorded prompts stable; it must still be the generator's (regenerate it when this fails:
    # python -m rvlab.agents.request_examples)
    made = [{"text": e.text, "checks": list(e.checks), "fixtures": e.fixtures} for e in rx.make_bank()]
    assert json.loads(rx.prompts.load_example_template(rx.BANK_FILE)) == made


def test_examples_name_no_object_of_any_scene_and_their_checks_validate():
    bank = rx._bank()
    assert len(bank) >= 100 and any(e.fixtures for e in bank)
    scene = _scene_names() - {"block"}  # fixture names stay (a drawer is a drawer); cubes and cylinders do not
    for e in bank:
        said = set(re.findall(r"\b\w+_\w+\b", e.text + json.dumps(e.checks)))
        assert not said & scene, (e.text, said & scene)
        checks, problems = ck.validate_checks(_selected_named(list(e.checks)))  # one name per selector
        assert not problems and len(checks) == len(e.checks), (e.text, problems)


def _selected_named(value, names: dict | None = None):
    """The check with each selector (valid as one) standing for an object of its own, so the rest validates."""
    names = {} if names is None else names
    if isinstance(value, dict) and is_selector(value):
        return names.setdefault(json.dumps(value, sort_keys=True), f"selected_{len(names)}")
    if isinstance(value, dict):
        return {k: _selected_named(v, names) for k, v in value.items()}
    if isinstance(value, list):
        return [_selected_named(v, names) for v in value]
    return value


def test_an_object_said_by_a_selector_is_written_as_that_selector():
    bank = [e for e in rx.make_bank(draws=120, seed=7)]
    selected = [e for e in bank if "nearest" in e.text or "furthest" in e.text or "farthest" in e.text]
    assert selected
    for e in selected:
        assert "select" in json.dumps(e.checks), e.text
    for e in bank:  # every placeholder the checks name is said in the words
        named = set(PLACEHOLDER.findall(json.dumps(e.checks)))
        assert named <= set(PLACEHOLDER.findall(e.text)) | named_in_unsaid_guards(e), e.text


def named_in_unsaid_guards(e: rx.Example) -> set[str]:
    """Objects only an unsaid guard names ("everything else stays" left implicit)."""
    return {n for c in e.checks if c["check"] in ("unchanged", "on_table") for n in PLACEHOLDER.findall(json.dumps(c))}


def test_the_chosen_examples_share_a_predicate_with_the_request_and_fit_the_scene():
    # generated requests (another seed than the bank's): the first example chosen shows one of its predicates
    rng = random.Random(4242)
    hits = total = 0
    for _ in range(300):
        fixtures = rng.random() < 0.25
        goal = draw_fixture_goal(rng) if fixtures else draw_goal(rng, blind_share=0.0)
        if len(goal.checks) > 3:
            continue
        for p in phrasings(goal, rng, k=1):
            chosen = rx.similar_examples(p.text, goal.observation, 2)
            allowed = rx._allowed(goal.observation)
            assert all(e.predicates <= allowed and (fixtures or not e.fixtures) for e in chosen)
            assert len({e.predicates for e in chosen}) == len(chosen)
            total += 1
            hits += bool(chosen and chosen[0].predicates & {c["check"] for c in p.intended})
    assert total >= 30 and hits >= 0.85 * total, (hits, total)


def test_fixed_examples_leave_the_prompt_as_it_was_and_similar_adds_them():
    obs = seeded_observation("tabletop", 0)
    request = "line up the cubes from left to right"
    fixed, similar = (build_prompt(obs, request=request, request_examples=m) for m in ("fixed", "similar"))
    assert "$similar" not in fixed and "Requests like this one" not in fixed
    added = rx.examples_text(request, obs)
    assert added and similar == fixed.replace('"tol": 0.01}]}\n\n## Request from',
                                              '"tol": 0.01}]}' + added + "\n\n## Request from", 1)
