"""A person's words to checks: the model writes relations and references, rvlab computes every number.

The request prompt (and the schema sent with it) offers the relational predicates and selectors that the
curriculum's prompt does not (issue 29): a reply with an offset or a selector is resolved on the start scene and
validated like any other; the selectors it used are shown resolved. The curriculum's own prompt is unchanged.
"""

from __future__ import annotations

import json

import jsonschema
import pytest

from rvlab.agents import curriculum as cur
from rvlab.agents.scene_schema import proposal_schema
from rvlab.goals import vocabulary as ck
from rvlab.goals.observe import seeded_observation
from rvlab.goals.selectors import resolve
from rvlab.tasks.given import prepare
from rvlab.tasks.taskfile import TaskSpec
from test_agents_support import FakeLLM, scripted_settings

SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")


def _reply(checks):
    return json.dumps({"name": "words_task", "description": "d", "success_criteria": "s", "checks": checks,
                       "difficulty": 3, "required_skills": []})


@pytest.mark.parametrize("scene", SCENES)
def test_the_request_prompt_offers_relations_and_selectors_and_the_curriculum_prompt_does_not(scene):
    obs = seeded_observation(scene, None)
    request = cur.build_prompt(obs, request="do something")
    own = cur.build_prompt(obs)
    for name in ("offset", "between", "beside"):
        assert f"- {name}(" in request and f"- {name}(" not in own
    assert '"select"' in request and '"select"' not in own
    schema = json.dumps(proposal_schema(obs, ck.request_vocabulary(obs), with_selectors=True))
    assert '"offset"' in schema and '"select"' in schema
    assert '"offset"' not in json.dumps(proposal_schema(obs, ck.prompt_vocabulary(obs)))


@pytest.mark.parametrize("scene", SCENES)
def test_a_reply_with_a_selector_and_an_offset_is_resolved_and_validated(scene):
    obs = seeded_observation(scene, None)
    names = sorted(obs["objects"])
    ref = names[0]
    sel = {"select": "furthest", "to": ref, "kind": "object"}
    picked = resolve(sel, obs)
    checks = [{"check": "offset", "obj": sel, "d": 0.04, "direction": "towards_robot", "tol": 0.01},
              {"check": "on_table", "obj": sel, "tol": 0.01},
              {"check": "unchanged", "except": [sel], "tol": 0.01}]
    jsonschema.validate(json.loads(_reply(checks)), proposal_schema(obs, ck.request_vocabulary(obs), with_selectors=True))
    llm = FakeLLM({"words": [_reply(checks)]})
    given = prepare(TaskSpec(name="t", description="move the thing furthest from there a bit closer"), obs,
                    llm=llm, settings=scripted_settings())
    assert llm.prompts[0][0] == "words"
    assert given.checks_origin == "llm" and given.proposal is not None, given.problems
    got = [c.to_dict() if hasattr(c, "to_dict") else dict(c) for c in given.proposal.checks]
    assert got[0]["obj"] == picked and got[0]["check"] == "offset"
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
    schema = proposal_schema(obs, ck.request_vocabulary(obs), with_selectors=True)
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
    texts = {k: v for k, v in schema["properties"].items() if v.get("type") == "string"}
    assert texts and all("maxLength" in v for v in texts.values())  # a text run on is closed too
    assert "maxItems" in schema["properties"]["required_skills"]
