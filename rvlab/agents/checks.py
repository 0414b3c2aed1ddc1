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

This module is the one table, `PREDICATES`, and everything derived from it: validation and normalisation,
evaluation, the prompt vocabulary and the JSON schema. What each predicate measures (the geometry on the
observations, and the wording of its detail) is in rvlab.agents.check_geometry; the names callers use from there
(`CheckError`, `half_extents_xy`, `AXES`) are re-exported here.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Collection, Mapping, Sequence

from rvlab.agents import check_geometry as geo
from rvlab.agents.check_geometry import AXES, CheckError, half_extents_xy

__all__ = ["AXES", "ALIASES", "Arg", "CHECK_SCHEMA", "CheckError", "CheckResult", "DEFAULT_TOL", "MAX_TOL", "PREDICATES",
           "Predicate", "all_passed", "evaluate", "evaluate_all", "format_results", "half_extents_xy", "moved_objects",
           "normalize_check", "predicate_schema", "resolve_name", "validate_checks", "vocabulary_text"]

Obs = Mapping[str, Any]

DEFAULT_TOL = 0.01
MAX_TOL = 0.05


@dataclass
class CheckResult:
    name: str
    passed: bool
    detail: str
    measured: dict[str, Any]
    check: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "passed": self.passed, "detail": self.detail, "measured": self.measured,
                "check": self.check}


@dataclass(frozen=True)
class Arg:
    """One predicate argument. kind: object, objects, object_or_objects, xyz, xy, number, axis."""

    name: str
    kind: str
    required: bool = True
    default: Any = None
    low: float | None = None  # numbers: allowed range (low exclusive when 0)
    high: float | None = None
    axes: tuple[str, ...] = ("x", "y")
    min_items: int = 1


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

PREDICATES: dict[str, Predicate] = {p.name: p for p in (
    Predicate("at", (Arg("obj", "object"), Arg("xyz", "xyz"), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "centre within tol of xyz", geo.at, moves=("obj",)),
    Predicate("near_xy", (Arg("obj", "object"), Arg("xy", "xy"), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "centre within tol of xy, any height", geo.near_xy, moves=("obj",)),
    Predicate("on_top", (Arg("a", "object"), Arg("b", "object_or_objects"),
                         Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "a rests on b (b may be a list: a rests across all)", geo.on_top, moves=("a",)),
    Predicate("in_box", (Arg("obj", "object"), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "obj lies inside the box", geo.in_box,
              moves=("obj",)),
    Predicate("aligned", (Arg("objs", "objects", min_items=2), Arg("axis", "axis"),
                          Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "a straight row along axis", geo.aligned, moves=("objs",)),
    Predicate("spacing", (Arg("objs", "objects", min_items=2), Arg("d", "number", low=0, high=0.5),
                          Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL),
                          Arg("axis", "axis", False, None)),
              "neighbours in list order d apart", geo.spacing,
              moves=("objs",)),
    Predicate("order", (Arg("objs", "objects", min_items=2), Arg("axis", "axis", axes=("x", "y", "z")),
                        Arg("min_gap", "number", False, 0.01, 0, 0.5)),
              "coordinate on axis increases in list order", geo.order, moves=("objs",)),
    Predicate("unchanged", (Arg("objs", "objects", False, None), Arg("except", "objects", False, None),
                            Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "objs (or all but except) did not move", geo.unchanged, goal=False),
    Predicate("lifted", (Arg("obj", "object"), Arg("dz", "number", low=0, high=0.5)),
              "centre rose by at least dz", geo.lifted, moves=("obj",)),
    Predicate("height_of", (Arg("obj", "object"), Arg("z", "number", low=-0.001, high=0.6),
                            Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "centre height within tol of z", geo.height_of, moves=("obj",)),
    Predicate("on_table", (Arg("obj", "object"), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "resting on the table", geo.on_table, goal=False),
    Predicate("stack", (Arg("objs", "objects", min_items=2), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "a tower, bottom first, on the table", geo.stack, moves=("objs",)),
)}

ALIASES = {"predicate": "check", "type": "check", "object": "obj", "objects": "objs"}


# ------------------------------------------------------------------------------------------ validation

def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_FILLER = {"the", "a", "an", "one", "object"}


def resolve_name(value: Any, objects: Collection[str] | None) -> Any:
    """An object written the way people (and small models) write it, `green_cube`, `the yellow cube`,
    `Cube_Red`, as the one scene object whose name has the same words; anything else unchanged (validation
    then names the problem). Only an unambiguous match is taken."""
    if objects is None or not isinstance(value, str) or value in objects:
        return value
    words = {w for w in re.split(r"[^a-z0-9]+", value.lower()) if w and w not in _FILLER}
    if not words:
        return value
    same = [o for o in objects if set(re.split(r"[^a-z0-9]+", o.lower())) == words]
    return same[0] if len(same) == 1 else value


def _check_arg(pred: str, arg: Arg, value: Any, objects: Collection[str] | None) -> tuple[Any, list[str]]:
    """Validate and normalise one argument value: (value, problems)."""
    where = f"check {pred}: {arg.name!r}"
    allowed = ", ".join(objects) if objects is not None else ""

    def known(name: Any) -> list[str]:
        if not isinstance(name, str):
            return [f"{where} must name an object (a string), got {name!r}"]
        if objects is not None and name not in objects:
            return [f"{where}: unknown object {name!r}; objects are {allowed}"]
        return []

    if arg.kind == "object":
        value = resolve_name(value, objects)
        return value, known(value)
    if arg.kind in ("objects", "object_or_objects"):
        if arg.kind == "object_or_objects" and isinstance(value, str):
            value = resolve_name(value, objects)
            return value, known(value)
        if not isinstance(value, list) or not value:
            return value, [f"{where} must be a list of object names"]
        value = [resolve_name(v, objects) for v in value]
        problems = [p for v in value for p in known(v)]
        if len(set(map(str, value))) != len(value):
            problems.append(f"{where} lists an object twice: {value}")
        if len(value) < arg.min_items:
            problems.append(f"{where} needs at least {arg.min_items} objects, got {len(value)}")
        return value, problems
    if arg.kind in ("xyz", "xy"):
        n = 3 if arg.kind == "xyz" else 2
        if not isinstance(value, (list, tuple)) or len(value) != n or not all(_is_number(v) for v in value):
            return value, [f"{where} must be a list of {n} numbers (metres), got {value!r}"]
        return [float(v) for v in value], []
    if arg.kind == "number":
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                return value, [f"{where} must be a number, got {value!r}"]
        if not _is_number(value):
            return value, [f"{where} must be a number, got {value!r}"]
        low, high = arg.low, arg.high
        if (low is not None and (value <= low if low == 0 else value < low)) or (high is not None and value > high):
            return value, [f"{where} = {value} is out of range ({'>' if low == 0 else '>='} {low}, <= {high})"]
        return float(value), []
    if arg.kind == "axis":
        if value not in arg.axes:
            return value, [f"{where} must be one of {', '.join(arg.axes)}, got {value!r}"]
        return value, []
    raise AssertionError(arg.kind)


def normalize_check(check: Any, objects: Collection[str] | None = None) -> tuple[dict[str, Any], list[str]]:
    """Validate one check against the vocabulary (and the scene's object names when given).

    Returns the check with aliases resolved and defaults filled in, and a list of problems, each naming
    what is allowed. An empty problem list means the check can be evaluated.
    """
    if not isinstance(check, Mapping):
        return {}, [f"a check must be a JSON object like {{\"check\": \"near_xy\", ...}}, got {check!r}"]
    data = {ALIASES.get(k, k): v for k, v in check.items()}
    name = data.get("check")
    if name not in PREDICATES:
        return dict(data), [f"unknown check {name!r}; allowed: {', '.join(PREDICATES)}"]
    pred = PREDICATES[name]
    out: dict[str, Any] = {"check": name}
    problems: list[str] = []
    arg_names = [a.name for a in pred.args]
    for key in data:
        if key != "check" and key not in arg_names:
            problems.append(f"check {name}: unknown argument {key!r}; arguments are {', '.join(arg_names)}")
    movable = [o for o in objects if o != "box"] if objects is not None else None
    for arg in pred.args:
        if arg.name not in data or data[arg.name] is None:
            if arg.required:
                problems.append(f"check {name}: missing argument {arg.name!r} ({pred.signature()})")
            elif arg.default is not None:
                out[arg.name] = arg.default
            continue
        value, arg_problems = _check_arg(name, arg, data[arg.name], movable)
        problems += arg_problems
        out[arg.name] = value
    if name == "unchanged" and not out.get("objs") and "except" not in out:
        problems.append("check unchanged: give 'objs' (objects that must not move) or 'except' "
                        "(every other object must not move)")
    if name == "on_top" and not problems:
        bases = out["b"] if isinstance(out["b"], list) else [out["b"]]
        if out["a"] in bases:
            problems.append(f"check on_top: an object cannot rest on itself ({out['a']!r})")
    if name == "stack" and not problems and len(out["objs"]) < 2:
        problems.append("check stack: needs at least 2 objects, bottom first")
    return out, problems


def validate_checks(checks: Any, objects: Collection[str] | None = None) -> tuple[list[dict[str, Any]], list[str]]:
    """Normalise a list of checks; problems are prefixed with the check's index."""
    if not isinstance(checks, list):
        return [], [f"'checks' must be a list of check objects, got {type(checks).__name__}"]
    out, problems = [], []
    for i, check in enumerate(checks):
        normalised, ps = normalize_check(check, objects)
        out.append(normalised)
        problems += [f"checks[{i}]: {p}" for p in ps]
    return out, problems


def evaluate(check: Mapping[str, Any], pre: Obs, post: Obs) -> CheckResult:
    """Evaluate one check on the pre/post observations; never raises (a bad check is a failed result)."""
    normalised, problems = normalize_check(check)
    name = str(normalised.get("check", "invalid"))
    if problems:
        return CheckResult(name, False, "invalid check: " + "; ".join(problems), {}, dict(check))
    try:
        passed, detail, measured = PREDICATES[name].fn(normalised, pre, post)
    except CheckError as exc:
        return CheckResult(name, False, str(exc), {}, normalised)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        return CheckResult(name, False, f"could not evaluate on this observation: {exc!r}", {}, normalised)
    return CheckResult(name, bool(passed), f"{name}: {detail}", measured, normalised)


def evaluate_all(checks: Sequence[Mapping[str, Any]], pre: Obs, post: Obs) -> list[CheckResult]:
    return [evaluate(c, pre, post) for c in checks]


def all_passed(results: Sequence[CheckResult]) -> bool | None:
    """True/False, or None when there were no checks (nothing was verified programmatically)."""
    return None if not results else all(r.passed for r in results)


def moved_objects(checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """The objects a task's checks ask to move (targets, supports excluded), in first-mention order."""
    out: list[str] = []
    for check in checks:
        pred = PREDICATES.get(str(check.get("check")))
        if pred is None:
            continue
        for arg in pred.moves:
            value = check.get(arg)
            for name in value if isinstance(value, list) else [value]:
                if isinstance(name, str) and name not in out:
                    out.append(name)
    return out


def format_results(results: Sequence[CheckResult], only_failed: bool = False) -> str:
    lines = [f"{'PASS' if r.passed else 'FAIL'} {r.detail}" for r in results if not (only_failed and r.passed)]
    return "\n".join(lines) if lines else "(none)"


def vocabulary_text() -> str:
    """The predicate list for the curriculum prompt: one compact line each."""
    return "\n".join(f"- {p.signature()}: {p.doc}" for p in PREDICATES.values())


# ---------------------------------------------------------------------------------------- JSON schema

def _arg_schema(arg: Arg) -> dict[str, Any]:
    number = {"type": "number"}
    name = {"type": "string"}
    names = {"type": "array", "items": name, "minItems": arg.min_items}
    return {
        "object": name, "objects": names, "object_or_objects": {"anyOf": [name, names]},
        "xyz": {"type": "array", "items": number, "minItems": 3, "maxItems": 3},
        "xy": {"type": "array", "items": number, "minItems": 2, "maxItems": 2},
        "number": number, "axis": {"type": "string", "enum": list(arg.axes)},
    }[arg.kind]


def predicate_schema(pred: Predicate) -> dict[str, Any]:
    props: dict[str, Any] = {"check": {"type": "string", "enum": [pred.name]}}
    props.update({a.name: _arg_schema(a) for a in pred.args})
    return {"type": "object", "properties": props, "required": ["check"] + [a.name for a in pred.args if a.required],
            "additionalProperties": False}


CHECK_SCHEMA: dict[str, Any] = {"anyOf": [predicate_schema(p) for p in PREDICATES.values()]}
"""JSON schema of one check (for structured output of task proposals)."""
