"""A person's words to checks: the model writes relations and references, rvlab computes every number.

The request prompt (and the schema sent with it) offers the relational predicates and selectors that the
curriculum's prompt does not (issue 29): a reply with an offset or a selector is resolved on the start scene and
validated like any other; the selectors it used are shown resolved. The curriculum's own prompt is unchanged.
"""

from __future__ import annotations

import json
import random

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rvlab.agents import curriculum as cur
from rvlab.agents.request_examples import _with_units
from rvlab.agents.scene_schema import proposal_schema, request_schema
from rvlab.goals import vocabulary as ck
from rvlab.goals.args import is_number
from rvlab.goals.generate import draw_fixture_goal, draw_goal
from rvlab.goals.goal import known_objects
from rvlab.goals.observe import seeded_observation
from rvlab.goals.selectors import resolve
from rvlab.tasks.given import prepare
from rvlab.tasks.taskfile import TaskSpec
from test_agents_support import FakeLLM, scripted_settings

SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")


def _reply(checks):
    return json.dumps({"checks": checks})  # the request's reply holds the checks alone


@pytest.mark.parametrize("scene", SCENES)
def test_the_request_prompt_offers_relations_and_selectors_and_the_curriculum_prompt_does_not(scene):
    obs = seeded_observation(scene, None)
    request = cur.build_prompt(obs, request="do something")
    own = cur.build_prompt(obs)
    for name in ("offset", "between", "beside"):
        assert f"- {name}(" in request and f"- {name}(" not in own
    assert '"select"' in request and '"select"' not in own
    schema = json.dumps(request_schema(obs))
    assert '"offset"' in schema and '"select"' in schema
    assert '"offset"' not in json.dumps(proposal_schema(obs, ck.prompt_vocabulary(obs)))


@pytest.mark.parametrize("scene", SCENES)
def test_a_reply_with_a_selector_and_an_offset_is_resolved_and_validated(scene):
    obs = seeded_observation(scene, None)
    names = sorted(obs["objects"])
    ref = names[0]
    sel = {"select": "furthest", "to": ref, "kind": "object"}
    picked = resolve(sel, obs)
    checks = [{"check": "offset", "obj": sel, "d": "4 cm", "direction": "towards_robot", "tol": 0.01},
              {"check": "on_table", "obj": sel, "tol": 0.01},
              {"check": "unchanged", "except": [sel], "tol": 0.01}]
    jsonschema.validate(json.loads(_reply(checks)), request_schema(obs))
    llm = FakeLLM({"words": [_reply(checks)]})
    given = prepare(TaskSpec(name="t", description="move the thing furthest from there 4 cm closer to me"), obs,
                    llm=llm, settings=scripted_settings())
    assert llm.prompts[0][0] == "words"
    assert given.checks_origin == "llm" and given.proposal is not None, given.problems
    got = [c.to_dict() if hasattr(c, "to_dict") else dict(c) for c in given.proposal.checks]
    assert got[0]["obj"] == picked and got[0]["check"] == "offset" and got[0]["d"] == pytest.approx(0.04)
    assert got[2]["except"] == [picked]
    assert any(line.endswith(f"= {picked}") for line in given.selected)


def test_a_selector_that_picks_nothing_is_sent_back_to_the_model_with_its_reason():
    obs = seeded_observation("tabletop", None)  # cubes only: no cylinder to pick
    bad = [{"check": "in_box", "obj": {"select": "leftmost", "kind": "cylinder"}, "tol": 0.01}]
    good = [{"check": "in_box", "obj": {"select": "leftmost", "kind": "cube"}, "tol": 0.01}]
    llm = FakeLLM({"words": [_reply(bad), _reply(good)]})
    result = cur.Curriculum(llm, scripted_settings()).propose(obs, request="the leftmost cylinder into the box")
    assert result.ok and len(result.calls) == 2
    assert result.rejected and result.rejected[0][0].startswith("checks[0].obj")
    assert result.proposal.checks[0].to_dict()["obj"] == resolve({"select": "leftmost", "kind": "cube"}, obs)


@pytest.mark.parametrize("scene", [*SCENES, "workshop"])
def test_no_list_in_the_request_schema_is_unbounded(scene):
    """Every array of the request's schema (names and selectors, coordinates) has a bound no larger than the scene
    can fill, so constrained decoding closes a list a small model would otherwise run on with (a run of the
    same names to the token limit, no JSON at all): the real 1.5B model did so on generated phrasings."""
    obs = seeded_observation(scene, 0)
    schema = request_schema(obs)
    n = len(obs["objects"])

    def arrays(node):
        if isinstance(node, dict):
            if node.get("type") == "array" or "items" in node:
                yield node
            for v in node.values():
                yield from arrays(v)
        elif isinstance(node, list):
            for v in node:
                yield from arrays(v)

    checks = schema["properties"]["checks"]
    found = [a for a in arrays(checks["items"])]
    assert found and all("maxItems" in a for a in found), [a for a in found if "maxItems" not in a][:2]
    assert all(a["maxItems"] <= max(n, 3) for a in found)
    repeated = {"check": "stack", "objs": [sorted(obs["objects"])[0]] * (n + 1)}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"checks": [repeated]}, {"type": "object", "properties": {"checks": checks}})
    assert list(schema["properties"]) == ["checks"]  # no text to run on: the request is the task's words
    bound = checks["maxItems"]  # nor a list of checks: one offset repeated to the token limit is refused
    assert 2 * n <= bound <= 2 * n + 2
    one = {"check": "in_box" if obs.get("box") else "on_table", "obj": sorted(obs["objects"])[0]}
    jsonschema.validate({"checks": [one] * bound}, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"checks": [one] * (bound + 1)}, schema)
    proposal = proposal_schema(obs, ck.prompt_vocabulary(obs))  # the curriculum's own proposals have texts
    texts = {k: v for k, v in proposal["properties"].items() if v.get("type") == "string"}
    assert texts and all("maxLength" in v for v in texts.values())  # a text run on is closed too
    assert "maxItems" in proposal["properties"]["required_skills"]


@pytest.mark.parametrize("scene", SCENES)
def test_lengths_written_with_their_units_are_converted_by_rvlab(scene):
    """A length as the request says it ("10.5 cm", "45 mm") is what the schema offers and what validation
    reads, in metres; the model never converts. A bare number stays metres, and one out of range as metres is
    sent back with the unit to write."""
    obs = seeded_observation(scene, None)
    names = sorted(o for o in obs["objects"] if o.startswith("cube"))
    a, b, c = names[:3]
    checks = [{"check": "spacing", "objs": [a, b, c], "d": "10.5 cm", "axis": "y", "tol": 0.01},
              {"check": "aligned", "objs": [a, b, c], "axis": "y", "tol": 0.01},
              {"check": "unchanged", "except": [a, b, c], "tol": 0.01}]
    jsonschema.validate(json.loads(_reply(checks)), request_schema(obs))
    bare = [dict(checks[0], d=10.5)] + checks[1:]  # as a model not held to the schema may write it
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(json.loads(_reply(bare)), request_schema(obs))
    llm, settings_ = FakeLLM({"words": [_reply(bare), _reply(checks)]}), scripted_settings()
    result = cur.Curriculum(llm, settings_).propose(obs, request="space them 10.5 cm apart along y")
    assert result.ok and len(result.calls) == 2, result.problems
    words = settings_.llm.role("words")  # the re-ask is warmer: the same prompt at 0.1 gave the same reply
    assert llm.temperatures == [words.temperature, words.retry_temperature] and words.retry_temperature > 0.1
    assert "out of range" in result.rejected[0][0] and '"10.5 cm"' in result.rejected[0][0]
    got = [ch.to_dict() for ch in result.proposal.checks]
    assert got[0]["d"] == pytest.approx(0.105)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 100_000))
def test_generated_goals_written_with_units_fit_the_schema_and_mean_the_same(seed):
    """Any drawn goal, its lengths and angles written as the request's schema has the model write them (the
    examples' form, `request_examples._with_units`), is a reply the schema admits and validates to the same
    checks as the goal in metres and radians."""
    rng = random.Random(seed)
    drawn = draw_fixture_goal(rng) if seed % 4 == 0 else draw_goal(rng)
    said = [_with_units(c) for c in drawn.checks]
    try:
        jsonschema.validate({"checks": said}, request_schema(drawn.observation))
    except jsonschema.ValidationError as exc:  # only a predicate the request does not offer may be refused
        assert exc.validator == "anyOf" and not all(c["check"] in ck.request_vocabulary(drawn.observation)
                                                     for c in drawn.checks), exc.message[:300]
    names = known_objects(drawn.observation)
    written, problems = ck.validate_checks(said, names)
    meant, _ = ck.validate_checks(drawn.checks, names)
    assert problems == []
    assert [c.to_dict() for c in written] == [_approx(c.to_dict()) for c in meant]  # said to 0.1 mm and 0.01 deg


def _approx(check: dict) -> dict:
    return {k: pytest.approx(v, abs=2e-4) if is_number(v) else v for k, v in check.items()}
