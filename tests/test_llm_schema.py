"""Constrained decoding: the schema sent with a request for checks is built from the registry and the scene, so
no reply that follows it is an invalid goal.

Generated, not listed: Hypothesis draws checks from the schema itself (a strategy read off the schema) on every
scene and on seeded layouts, and each one must pass the same validation a proposal meets, but for what only
a predicate's arguments taken together can break (its `extra_problems`), which a schema cannot say. The schema offers
exactly the prompt's predicates, the scene's names as enums (the box only where there is one, never as an
object to move), every number within its argument's range; and it is what the request carries, through the
real Ollama client to the fake server (`format`) and through the OpenAI-compatible one (`response_format`).
"""

from __future__ import annotations

import json
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from fake_ollama import FakeOllama
from rvlab.goals.goal import known_objects
from rvlab.agents import scene_schema
from rvlab.agents.scene_schema import COORD_LIMIT, check_schema, proposal_schema
from rvlab.goals import vocabulary as ck
from rvlab.goals.args import MAX_TOL
from rvlab.goals.observe import seeded_observation
from rvlab.goals.predicates import REGISTRY
from rvlab.tasks.given import prepare
from rvlab.tasks.taskfile import TaskSpec

LAYOUTS = [("tabletop", None), ("six_cubes", None), ("cubes_and_cylinders", None), ("tabletop", 7),
           ("cubes_and_cylinders", 12)]


def from_schema(schema: dict[str, Any]) -> st.SearchStrategy[Any]:
    """Values the schema admits, for the subset scene_schema writes (anyOf, enum, object, array, number)."""
    if "anyOf" in schema:
        return st.one_of([from_schema(s) for s in schema["anyOf"]])
    if "enum" in schema:
        return st.sampled_from(schema["enum"])
    kind = schema["type"]
    if kind == "number":
        low = schema.get("minimum", schema.get("exclusiveMinimum", -1e6))
        return st.floats(low, schema.get("maximum", 1e6), exclude_min="exclusiveMinimum" in schema,
                         allow_nan=False, allow_infinity=False)
    if kind == "array":
        return st.lists(from_schema(schema["items"]), min_size=schema.get("minItems", 0),
                        max_size=schema.get("maxItems", 6), unique=schema.get("uniqueItems", False))
    assert kind == "object", schema
    props, required = schema["properties"], set(schema["required"])
    optional = [k for k in props if k not in required]
    return st.fixed_dictionaries({k: from_schema(props[k]) for k in props if k in required},
                                 optional={k: from_schema(props[k]) for k in optional})


@pytest.mark.parametrize("scene,seed", LAYOUTS)
def test_every_check_the_schema_admits_is_valid(scene, seed):
    obs = seeded_observation(scene, seed)
    objects = known_objects(obs)

    @settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(from_schema(check_schema(obs)))
    def valid(check):
        normalised, problems = ck.normalize_check(check, objects)
        # every argument alone is valid; what only the arguments together can break (an object resting on
        # itself, an `unchanged` naming neither list) is each predicate's own `extra_problems`, re-asked
        assert problems == REGISTRY[check["check"]].extra_problems(normalised), (check, problems)

    valid()


@pytest.mark.parametrize("scene,seed", LAYOUTS)
def test_the_schema_names_this_scene_and_the_prompts_predicates(scene, seed):
    obs = seeded_observation(scene, seed)
    options = {o["properties"]["check"]["enum"][0]: o for o in check_schema(obs)["anyOf"]}
    offered = [line.split("(", 1)[0][2:] for line in ck.vocabulary_text().splitlines()]
    assert list(options) == [p for p in offered if obs.get("box") or p != "in_box"]
    movable = list(obs["objects"])
    assert options["on_top"]["properties"]["a"]["enum"] == movable  # what the task moves: never the box
    assert options["on_top"]["properties"]["b"]["anyOf"][0]["enum"] == movable
    assert options["near_xy"]["properties"]["tol"] == {"type": "number", "exclusiveMinimum": 0, "maximum": MAX_TOL}
    assert options["near_xy"]["properties"]["xy"]["items"]["maximum"] == COORD_LIMIT
    assert options["unchanged"]["properties"]["except"]["items"]["enum"] == movable
    whole = proposal_schema(obs)
    assert whole["properties"]["checks"]["items"] == check_schema(obs)
    assert list(whole["properties"]) == ["name", "description", "success_criteria", "checks", "difficulty",
                                         "required_skills"]


def test_what_the_old_schema_let_through_this_one_refuses():
    """The failures the words measurement saw: a referring phrase as a name, a tolerance past the limit, an
    unknown predicate; each admitted by the scene-free schema, none by this scene's."""
    obs = seeded_observation("tabletop", None)
    options = {o["properties"]["check"]["enum"][0]: o for o in check_schema(obs)["anyOf"]}
    assert "closest cube to the box" not in options["in_box"]["properties"]["obj"]["enum"]
    assert options["in_box"]["properties"]["tol"]["maximum"] == MAX_TOL < 0.2
    assert "inside" not in options and options["in_box"]["additionalProperties"] is False
    old = {o["properties"]["check"]["enum"][0]: o for o in ck.CHECK_SCHEMA["anyOf"]}
    assert "enum" not in old["in_box"]["properties"]["obj"]  # the scene-free schema took any string


def request_schema(obs: dict[str, Any]) -> dict[str, Any]:
    """The schema a person's request is sent with: its checks alone, in the request prompt's vocabulary, with
    selectors where names go and units where lengths go."""
    schema = scene_schema.request_schema(obs)
    assert schema["required"] == ["checks"] and list(schema["properties"]) == ["checks"]
    assert schema["properties"]["checks"]["items"] == check_schema(obs, ck.request_vocabulary(obs),
                                                                   with_selectors=True, with_units=True)
    return schema


def _ollama_settings(url: str):
    from rvlab.config import Settings

    s = Settings()
    s.llm.backend, s.llm.ollama_host, s.llm.retries = "ollama", url, 0
    return s


def test_the_request_for_checks_carries_the_scene_schema_to_ollama():
    from rvlab.agents.llm import make_backend

    obs = seeded_observation("cubes_and_cylinders", None)
    spec = TaskSpec(name="tidy_words", description="make it look neat over there, thanks")
    with FakeOllama() as fake:
        settings_ = _ollama_settings(fake.url)
        prepare(spec, obs, llm=make_backend(settings_), settings=settings_, source="user")
        bodies = [r.body for r in fake.chat_requests()]
    assert bodies and all(b.get("format") == request_schema(obs) for b in bodies)


def test_the_openai_compatible_request_carries_it_as_response_format():
    from rvlab.agents.llm import make_backend

    obs = seeded_observation("six_cubes", None)
    spec = TaskSpec(name="tidy_words", description="make it look neat over there, thanks")
    with FakeOllama() as fake:
        settings_ = _ollama_settings(fake.url)
        settings_.llm.backend, settings_.llm.openai_base_url = "openai", fake.url + "/v1"
        prepare(spec, obs, llm=make_backend(settings_), settings=settings_, source="user")
        bodies = [r.body for r in fake.chat_requests()]
    assert bodies
    for body in bodies:
        sent = body["response_format"]
        assert sent["type"] == "json_schema" and sent["json_schema"]["schema"] == request_schema(obs)
        assert json.dumps(sent).count('"in_box"') == 0  # six_cubes has no box
