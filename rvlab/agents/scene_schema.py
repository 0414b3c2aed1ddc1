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
neither list: each predicate's `extra_problems`) and a goal no state meets, stays validation's and the
solver's; the grammar engines ignore what they do not support (llama.cpp: number bounds), which only makes the
schema looser, never wrong. Each check's shape (JSON types, required arguments, item counts) is
goals.vocabulary.predicate_schema's; this module only narrows it to one scene. Replays compare the prompt's
messages, not the schema, so recorded runs replay unchanged (rvlab.agents.llm.replay).
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence

from rvlab.goals.goal import known_objects
from rvlab.agents.proposal import PROPOSAL_SCHEMA, REQUEST_SCHEMA
from rvlab.goals import vocabulary as ck
from rvlab.goals import selectors
from rvlab.goals.args import Arg, quantity_pattern
from rvlab.goals.predicates import REGISTRY

__all__ = ["COORD_LIMIT", "check_schema", "max_request_checks", "proposal_schema", "request_schema",
           "selector_schemas"]

COORD_LIMIT = 1.0
"""|x|, |y| and z of a point in a check, metres: beyond the Panda's reach (0.855 m from the shoulder) on every
side, so no reachable spot is cut off and no absurd one (a coordinate in centimetres, 45.0) can be written."""


def selector_schemas(observation: Mapping[str, Any], names: Sequence[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The schemas of a selector (rvlab.goals.selectors) in this scene: (one object, a list of objects). `to`
    names an object, the robot or the box; `kind` and `color` only what the scene has."""
    colours = sorted({str(o["color"]) for o in (observation.get("objects") or {}).values() if o.get("color")})
    to = list(names) + ["robot"] + (["box"] if observation.get("box") else [])
    props = {"to": {"type": "string", "enum": to}, "kind": {"type": "string", "enum": list(selectors.KINDS)}}
    if colours:
        props["color"] = {"type": "string", "enum": colours}

    def shape(how: Sequence[str]) -> dict[str, Any]:
        """`to` required where the selector is measured from something and absent elsewhere, so the grammar
        cannot write an `in_box` from an object (the 1.5B model did: `rvlab bench words --no-rules`)."""
        measured = [h for h in how if h in selectors.MEASURED]
        plain = [h for h in how if h not in selectors.MEASURED]
        rest = {k: v for k, v in props.items() if k != "to"}
        return {"anyOf": [
            {"type": "object", "properties": {"select": {"type": "string", "enum": measured}, **props},
             "required": ["select", "to"], "additionalProperties": False},
            {"type": "object", "properties": {"select": {"type": "string", "enum": plain}, **rest},
             "required": ["select"], "additionalProperties": False}]}
    many = tuple(m for m in selectors.MANY if m != "in_box" or observation.get("box"))  # the ones in a box it has
    return shape(selectors.ONE), shape(selectors.ONE + many)


def _narrowed(arg: Arg, shape: dict[str, Any], names: Sequence[str], fixtures: Sequence[str] = (),
              select: tuple[dict[str, Any], dict[str, Any]] | None = None, units: bool = False) -> dict[str, Any]:
    """The argument's schema in every scene (`shape`, goals.vocabulary.predicate_schema: its JSON types and item
    counts) narrowed to this scene: names as enums, numbers and coordinates with their bounds. Built on the
    shape rather than beside it, so an argument kind or item count is said in one place. `select` (the
    request prompt's: `selector_schemas`): an object may also be written as a selector, which rvlab resolves
    to scene names before validation. `units` (the request's too): a length or an angle is written with its
    unit ("10.5 cm", `rvlab.goals.args.quantity`), which rvlab converts; validation still takes a bare number
    as metres (or radians) from anything else that writes checks."""
    out = copy.deepcopy(shape)
    if arg.kind == "fixture":  # the scene's drawers and lidded boxes (offered only where it has some)
        return out | {"enum": list(fixtures)}
    name = {"type": "string", "enum": list(names)}
    many = {"items": name, "maxItems": len(names), "uniqueItems": True}
    if select is not None:  # a list may hold names and selectors (one selector may name several objects), but
        # never more entries than the scene has objects: more repeat one, and with no bound a small model's
        # list ran on to the reply's token limit (repeating the same names), so the reply was no JSON at all
        many = {"items": {"anyOf": [name, select[1]]}, "maxItems": len(names), "uniqueItems": True}
    if arg.kind == "object":
        return (out | name) if select is None else {"anyOf": [out | name, select[0]]}
    if arg.kind == "objects":
        return out | many
    if arg.kind == "object_or_objects":
        one, several = out["anyOf"]
        return {"anyOf": [one | name, several | many] + ([select[1]] if select is not None else [])}
    if arg.kind in ("xy", "xyz"):
        out["items"] |= {"minimum": -COORD_LIMIT, "maximum": COORD_LIMIT}
    elif arg.kind == "number":
        if arg.low is not None:  # as rvlab.goals.args.check_arg reads it: a low of 0 is exclusive
            out["exclusiveMinimum" if arg.low == 0 else "minimum"] = arg.low
        if arg.high is not None:
            out["maximum"] = arg.high
        if units and arg.unit:  # only with its unit: offered a number too, the 1.5B model wrote 10.5 for
            # "10.5 cm" even when asked for the unit (llama.cpp's grammar does not hold number bounds)
            return {"type": "string", "pattern": quantity_pattern(arg.unit)}
    return out


def _predicate_schema(pred: ck.Predicate, movable: Sequence[str], fixtures: Sequence[str] = (),
                      select: tuple[dict[str, Any], dict[str, Any]] | None = None, units: bool = False,
                      box: bool = False) -> dict[str, Any]:
    schema = ck.predicate_schema(pred)
    schema["properties"].update({arg.name: _narrowed(arg, schema["properties"][arg.name],
                                                     [*movable, "box"] if arg.box and box else movable, fixtures,
                                                     select, units) for arg in pred.args})
    return schema


def _movable(observation: Mapping[str, Any]) -> list[str]:
    """The objects a check may name, as validation reads names (goals.predicates): every one but the box."""
    return [o for o in known_objects(observation) if o != "box"]


def check_schema(observation: Mapping[str, Any], vocabulary: tuple[str, ...] = ck.PROMPT_VOCABULARY,
                 with_selectors: bool = False, with_units: bool = False) -> dict[str, Any]:
    """The schema of one check in this scene: the prompt's predicates (`vocabulary`, as the prompt lists them),
    their arguments and the scene's names (or, `with_selectors`, a selector where a name goes; `with_units`, a
    length or angle with its unit where its number goes)."""
    movable = _movable(observation)
    box = bool(observation.get("box"))
    preds = [p for p in ck.PREDICATES.values()
             if REGISTRY[p.name].vocabulary in vocabulary and (box or not REGISTRY[p.name].needs_box)]
    fixtures = list(observation.get("articulated") or {})
    select = selector_schemas(observation, movable) if with_selectors else None
    return {"anyOf": [_predicate_schema(p, movable, fixtures, select, with_units, box) for p in preds]}


def proposal_schema(observation: Mapping[str, Any], vocabulary: tuple[str, ...] = ck.PROMPT_VOCABULARY,
                    with_selectors: bool = False) -> dict[str, Any]:
    """`PROPOSAL_SCHEMA` with its checks constrained to this scene (`check_schema`)."""
    schema = copy.deepcopy(PROPOSAL_SCHEMA)
    schema["properties"]["checks"]["items"] = check_schema(observation, vocabulary, with_selectors)
    return schema


def request_schema(observation: Mapping[str, Any]) -> dict[str, Any]:
    """`REQUEST_SCHEMA` (a person's words: the checks alone) with its checks constrained to this scene: the
    request's predicates, a selector where a name goes and a unit where a length or an angle goes."""
    schema = copy.deepcopy(REQUEST_SCHEMA)
    schema["properties"]["checks"]["items"] = check_schema(observation, ck.request_vocabulary(observation),
                                                           with_selectors=True, with_units=True)
    schema["properties"]["checks"]["maxItems"] = max_request_checks(observation)
    return schema


def max_request_checks(observation: Mapping[str, Any]) -> int:
    """The most checks a request's reply may hold: two for every object (a goal and its rest) and two guards.
    Why a bound: unbounded, the 1.5B model repeated one offset until the reply's 800-token limit (rvlab bench
    words --no-rules), and a cut reply is no JSON at all; no goal of the generator or the suites needs more."""
    return 2 * len(_movable(observation)) + 2
