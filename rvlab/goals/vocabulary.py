"""The programmatic critic: a small vocabulary of predicates evaluated on observation dicts.

A task proposal carries its success conditions as JSON checks, e.g.
    {"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01}
Schema: an object with `check` (the predicate name) plus that predicate's arguments (see `PREDICATES`,
`vocabulary_text()` and `CHECK_SCHEMA`). Aliases a small model tends to write are accepted: `predicate`
or `type` for `check`, `object` for `obj`, `objects` for `objs`. Lengths are metres, observation shapes as
in docs/ARCHITECTURE.md. Predicates about resting (on_top, in_box, on_table, stack) also require that the
gripper has let go of the object. Each evaluation returns a `CheckResult` with the measured numbers, so a failure
says by how much (the planner's next attempt and the report both need the numbers, not just "failed").

The robot is accurate to about a millimetre, so tolerances default to 1 cm and may not exceed 5 cm:
wide tolerances were the reference system's workaround for a robot that missed by centimetres.

The predicates themselves are the goal model's registry (rvlab.goals.predicates: one class each, owning its
arguments, validation, evaluation and the constraint it declares); this module is the agents' view of it, the
`PREDICATES` table derived from the registry and what the prompts need from it: the vocabulary text, the JSON
schema, lists of checks validated and evaluated. What each predicate measures is rvlab.goals.geometry; the
names callers use from there (`CheckError`, `half_extents_xy`, `AXES`) are re-exported here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Callable, Collection, Mapping, Sequence

from rvlab.goals import predicates as registry
from rvlab.goals.args import DEFAULT_TOL, MAX_TOL, Arg, resolve_name
from rvlab.goals.check import Check
from rvlab.goals.geometry import AXES, CheckError, half_extents_xy
from rvlab.goals.predicates import ALIASES, CheckResult
from rvlab.goals.predicates_articulated import VOCABULARY as ARTICULATED, vocabularies_for

__all__ = ["AXES", "ALIASES", "Arg", "Check", "CHECK_SCHEMA", "CheckError", "CheckResult", "DEFAULT_TOL", "MAX_TOL", "PREDICATES",
           "MAX_CHECKS", "Predicate", "all_passed", "evaluate", "evaluate_all", "format_results", "half_extents_xy",
           "moved_objects", "moving_objects", "normalize_check", "predicate_schema", "prompt_vocabulary",
           "resolve_name", "validate_checks", "vocabulary_text"]

Obs = Mapping[str, Any]


@dataclass(frozen=True)
class Predicate:
    name: str
    args: tuple[Arg, ...]
    doc: str
    fn: Callable[[dict[str, Any], Obs, Obs], tuple[bool, str, dict[str, Any]]]
    goal: bool = True  # asks for a change (False for guards such as `unchanged`)
    moves: tuple[str, ...] = ()  # argument names whose objects the task moves

    def signature(self) -> str:
        parts = [a.name if a.required else f"{a.name}={a.default}" for a in self.args]
        return f"{self.name}({', '.join(parts)})"


# ------------------------------------------------------------------------------------------------ table

PREDICATES: dict[str, Predicate] = {
    p.name: Predicate(p.name, p.args, p.doc, type(p).measure, goal=p.goal, moves=p.moves)
    for p in registry.REGISTRY.values()}
"""The registry seen as a table (rvlab.goals.predicates is where a predicate is defined)."""


# ------------------------------------------------------------------------------------------ validation

def normalize_check(check: Any, objects: Collection[str] | None = None) -> tuple[dict[str, Any], list[str]]:
    """Validate one check against the vocabulary (and the scene's object names when given): the registry's
    `normalize` (aliases resolved, defaults filled in, problems naming what is allowed)."""
    return registry.normalize(check, objects)


MAX_CHECKS = 64
"""Distinct checks one task may have. The biggest task anywhere (suites, ladder) has under 20; every check is
prompt text on every attempt, so 20,000 of them cost over a million tokens for nothing a check could add."""


MAX_PROBLEMS_PER_CHECK = 10
"""Problems named for one check; a check with 100,000 unknown objects or arguments gets one more line saying
how many were left out, not 100,000 lines (8 MB) in an error or a re-ask prompt."""


def _first_problems(problems: list[str]) -> list[str]:
    if len(problems) <= MAX_PROBLEMS_PER_CHECK:
        return problems
    left = len(problems) - MAX_PROBLEMS_PER_CHECK
    return problems[:MAX_PROBLEMS_PER_CHECK] + [f"and {left:,} more problem{'s' if left > 1 else ''} like these"]


def _check_key(check: Any) -> str:
    """What makes two checks the same check: equal JSON (key order aside)."""
    return json.dumps(check.to_dict() if isinstance(check, Check) else check, sort_keys=True, default=repr)


def validate_checks(checks: Any, objects: Collection[str] | None = None) -> tuple[list[Check], list[str]]:
    """Parse a list of checks into typed checks (`rvlab.goals.check.Check`, made here for every place a task
    enters); problems are prefixed with the check's index, and a check with problems is left out of the list.
    A check identical to an earlier one (as given, or once normalised) is dropped: it can change no verdict,
    only cost tokens. More than MAX_CHECKS distinct checks is one problem, found without normalising the rest."""
    if not isinstance(checks, list):
        return [], [f"'checks' must be a list of check objects, got {type(checks).__name__}"]
    out: list[Check] = []
    problems: list[str] = []
    count = 0  # distinct checks, valid or not
    seen, kept = set(), set()  # checks as given, and once normalised
    for i, check in enumerate(checks):
        raw = _check_key(check)
        if raw in seen:
            continue
        seen.add(raw)
        normalised, ps = normalize_check(check, objects)
        key = _check_key(normalised)
        if not ps and key in kept:
            continue
        kept.add(key)
        if count == MAX_CHECKS:
            return out, [f"checks: more than {MAX_CHECKS} distinct checks ({len(checks):,} given); a task has at "
                         f"most {MAX_CHECKS}"]
        count += 1
        if ps:
            problems += [f"checks[{i}]: {p}" for p in _first_problems(ps)]
        else:
            out.append(Check(registry.REGISTRY[normalised["check"]], normalised))
    return out, problems


def evaluate(check: Mapping[str, Any], pre: Obs, post: Obs) -> CheckResult:
    """Evaluate one check on the pre/post observations; never raises (a bad check is a failed result)."""
    return registry.evaluate(check, pre, post)


def evaluate_all(checks: Sequence[Mapping[str, Any]], pre: Obs, post: Obs) -> list[CheckResult]:
    return [c.evaluate(pre, post) if isinstance(c, Check) else evaluate(c, pre, post) for c in checks]


def all_passed(results: Sequence[CheckResult]) -> bool | None:
    """True/False, or None when there were no checks (nothing was verified programmatically)."""
    return None if not results else all(r.passed for r in results)


def moved_objects(checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """The objects a task's checks ask to move (targets, supports excluded), in first-mention order: the
    registry's answer (rvlab.goals.predicates.moved_objects, each predicate's own `moved`)."""
    return registry.moved_objects(checks)


def moving_objects(checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """The objects a task moves: those its checks ask to move (`moved_objects`) that no `unchanged` check keeps
    in place (a spacing check names its reference object too, which stays put when `unchanged` excepts only the
    other: each predicate's `keeps`). The one answer the planner, the skill validation and the decomposition give."""
    keeping = [(pred, c) for c in checks if (pred := registry.REGISTRY.get(str(c.get("check")))) is not None]
    return [m for m in moved_objects(checks) if not any(pred.keeps(c, m) for pred, c in keeping)]


def format_results(results: Sequence[CheckResult], only_failed: bool = False) -> str:
    lines = [f"{'PASS' if r.passed else 'FAIL'} {r.detail}" for r in results if not (only_failed and r.passed)]
    return "\n".join(lines) if lines else "(none)"


PROMPT_VOCABULARY = ("basic",)
"""The predicates the model's prompts and schema list (a predicate's `vocabulary`): the relational ones
(rvlab.goals.predicates_relational) are written by the phrase rules and task files and validated from anyone,
but kept out of the prompts so that every recorded prompt stays byte-identical until a recording offers them."""


def prompt_vocabulary(observation: Obs) -> tuple[str, ...]:
    """The vocabularies a prompt for this scene lists: `PROMPT_VOCABULARY`, plus the articulated predicates
    where the scene's observation has fixtures (rvlab.goals.predicates_articulated.vocabularies_for), so a
    scene without fixtures gets exactly the prompt text it always had."""
    return PROMPT_VOCABULARY + ((ARTICULATED,) if ARTICULATED in vocabularies_for(observation) else ())


REQUEST_VOCABULARY = ("relational",)
"""What the request prompt (a person's words to checks) lists beside `prompt_vocabulary`: the relational
predicates, so a small model writes a relation (an offset, beside, between) and rvlab computes the spot; asked
for a coordinate, it did the arithmetic wrong (issue 29). The curriculum's prompt does not list them: its
proposals are tasks of the model's own choosing, and its recordings stay byte-identical."""


def request_vocabulary(observation: Obs) -> tuple[str, ...]:
    """The vocabularies of the request prompt and its schema for this scene."""
    return prompt_vocabulary(observation) + REQUEST_VOCABULARY


def _in_prompt(name: str, vocabulary: tuple[str, ...]) -> bool:
    return registry.REGISTRY[name].vocabulary in vocabulary


def vocabulary_text(vocabulary: tuple[str, ...] = PROMPT_VOCABULARY) -> str:
    """The predicate list for the curriculum prompt: one compact line each."""
    return "\n".join(f"- {p.signature()}: {p.doc}" for p in PREDICATES.values() if _in_prompt(p.name, vocabulary))


# ---------------------------------------------------------------------------------------- JSON schema

def _arg_schema(arg: Arg) -> dict[str, Any]:
    number = {"type": "number"}
    name = {"type": "string"}
    names = {"type": "array", "items": name, "minItems": arg.min_items}
    return {
        "object": name, "objects": names, "object_or_objects": {"anyOf": [name, names]},
        "xyz": {"type": "array", "items": number, "minItems": 3, "maxItems": 3},
        "xy": {"type": "array", "items": number, "minItems": 2, "maxItems": 2},
        "number": number, "axis": {"type": "string", "enum": list(arg.axes)}, "fixture": name,
    }[arg.kind]


def predicate_schema(pred: Predicate) -> dict[str, Any]:
    props: dict[str, Any] = {"check": {"type": "string", "enum": [pred.name]}}
    props.update({a.name: _arg_schema(a) for a in pred.args})
    return {"type": "object", "properties": props, "required": ["check"] + [a.name for a in pred.args if a.required],
            "additionalProperties": False}


CHECK_SCHEMA: dict[str, Any] = {"anyOf": [predicate_schema(p) for p in PREDICATES.values()
                                          if _in_prompt(p.name, PROMPT_VOCABULARY)]}
"""JSON schema of one check (for structured output of task proposals)."""
