"""The JSON schema of a task proposal for one scene: constrained decoding that cannot produce an invalid goal.

Why: a small model turning words into checks wrote object names the scene does not have ("closest cube to the
box"), tolerances past the limit and predicates that do not exist; validation refused them, the task became
critic-only, and a critic-only task is a small model's guess. Ollama's `format` (a JSON schema) and the
OpenAI-compatible `response_format` (which llama.cpp's server compiles into a grammar) can only emit what the
schema allows, so the schema sent with the request names what this scene allows: the predicates the prompt
offers (from the registry, the same table that validates; `in_box` only where the scene has a box), each
predicate's argument names, the scene's object names as enums (the movable objects: no argument names the box)
and every number with its range. A reply that still fails validation is then a bug to report, not a
critic-only task.

What a schema cannot say, the arguments taken together (an object resting on itself, an `unchanged` naming
neither list: each predicate's `extra_problems`) and a goal no state meets, stays validation's and the solver's; the grammar engines ignore what they do not support (llama.cpp: number bounds), which only makes the
schema looser, never wrong. Replays compare the prompt's messages, not the schema, so recorded runs replay
unchanged (rvlab.agents.llm.replay).
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.agents.prompts import known_objects
from rvlab.agents.proposal import PROPOSAL_SCHEMA
from rvlab.goals.args import Arg
from rvlab.goals.predicates import REGISTRY

__all__ = ["COORD_LIMIT", "check_schema", "proposal_schema"]

COORD_LIMIT = 1.0
"""|x|, |y| and z of a point in a check, metres: beyond the Panda's reach (0.855 m from the shoulder) on every
side, so no reachable spot is cut off and no absurd one (a coordinate in centimetres, 45.0) can be written."""

_NEEDS_BOX = ("in_box",)  # predicates about the box: offered only where the scene has one


def _number(arg: Arg) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "number"}
    if arg.low is not None:
        out["exclusiveMinimum" if arg.low == 0 else "minimum"] = arg.low  # as rvlab.goals.args.check_arg reads it
    if arg.high is not None:
        out["maximum"] = arg.high
    return out


def _point(n: int) -> dict[str, Any]:
    coord = {"type": "number", "minimum": -COORD_LIMIT, "maximum": COORD_LIMIT}
    return {"type": "array", "items": coord, "minItems": n, "maxItems": n}


def _arg_schema(arg: Arg, names: Sequence[str], fixtures: Sequence[str] = ()) -> dict[str, Any]:
    if arg.kind == "fixture":  # the scene's drawers and lidded boxes (offered only where it has some)
        return {"type": "string", "enum": list(fixtures)}
    name = {"type": "string", "enum": list(names)}
    many = {"type": "array", "items": name, "minItems": arg.min_items, "maxItems": len(names), "uniqueItems": True}
    if arg.kind == "object":
        return name
    if arg.kind == "objects":
        return many
    if arg.kind == "object_or_objects":
        return {"anyOf": [name, many]}
    if arg.kind in ("xy", "xyz"):
        return _point(len(arg.kind))
    if arg.kind == "number":
        return _number(arg)
    if arg.kind == "axis":
        return {"type": "string", "enum": list(arg.axes)}
    raise AssertionError(arg.kind)


def _predicate_schema(pred: ck.Predicate, movable: Sequence[str], fixtures: Sequence[str] = ()) -> dict[str, Any]:
    props: dict[str, Any] = {"check": {"type": "string", "enum": [pred.name]}}
    props.update({arg.name: _arg_schema(arg, movable, fixtures) for arg in pred.args})
    return {"type": "object", "properties": props,
            "required": ["check"] + [a.name for a in pred.args if a.required], "additionalProperties": False}


def check_schema(observation: Mapping[str, Any],
                 vocabulary: tuple[str, ...] = ck.PROMPT_VOCABULARY) -> dict[str, Any]:
    """The schema of one check in this scene: the prompt's predicates (`vocabulary`, as the prompt lists them),
    their arguments and the scene's names."""
    movable = [o for o in known_objects(observation) if o != "box"]  # as validation reads names (goals.predicates)
    box = bool(observation.get("box"))
    preds = [p for p in ck.PREDICATES.values()
             if REGISTRY[p.name].vocabulary in vocabulary and (box or p.name not in _NEEDS_BOX)]
    fixtures = list(observation.get("articulated") or {})
    return {"anyOf": [_predicate_schema(p, movable, fixtures) for p in preds]}


def proposal_schema(observation: Mapping[str, Any],
                    vocabulary: tuple[str, ...] = ck.PROMPT_VOCABULARY) -> dict[str, Any]:
    """`PROPOSAL_SCHEMA` with its checks constrained to this scene (`check_schema`)."""
    schema = copy.deepcopy(PROPOSAL_SCHEMA)
    schema["properties"]["checks"]["items"] = check_schema(observation, vocabulary)
    return schema
