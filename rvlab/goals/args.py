"""A predicate's arguments: their kinds, defaults and ranges, and the validation of one value against a scene.

Why here: every predicate of the goal model (rvlab.goals.predicates) declares its arguments with `Arg`, and the
same declaration gives the validation messages (which a small model reads when it re-asks, so their wording
is part of the prompts), the defaults filled in and the JSON schema (rvlab.goals.vocabulary). Moved from
rvlab.goals.vocabulary unchanged.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Collection

from rvlab.textsafe import echo

__all__ = ["Arg", "DEFAULT_TOL", "MAX_TOL", "check_arg", "is_number", "resolve_name"]

DEFAULT_TOL = 0.01
MAX_TOL = 0.05


@dataclass(frozen=True)
class Arg:
    """One predicate argument. kind: object, objects, object_or_objects, xyz, xy, number, axis, fixture (a drawer
    or lidded box, named in the observation's `articulated`; checked when evaluated)."""

    name: str
    kind: str
    required: bool = True
    default: Any = None
    low: float | None = None  # numbers: allowed range (low exclusive when 0)
    high: float | None = None
    axes: tuple[str, ...] = ("x", "y")
    min_items: int = 1


def tol_arg() -> Arg:
    """The optional tolerance every positional predicate takes (1 cm by default, at most 5 cm)."""
    return Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)


def is_number(v: Any) -> bool:
    """A finite int or float (a bool is no number; an int too large for a float is none either: it would
    overflow wherever it is used as metres)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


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


def check_arg(pred: str, arg: Arg, value: Any, objects: Collection[str] | None) -> tuple[Any, list[str]]:
    """Validate and normalise one argument value: (value, problems)."""
    where = f"check {pred}: {arg.name!r}"
    allowed = ", ".join(objects) if objects is not None else ""

    def known(name: Any) -> list[str]:
        if not isinstance(name, str):
            return [f"{where} must name an object (a string), got {echo(name)}"]
        if objects is not None and name not in objects:
            return [f"{where}: unknown object {echo(name)}; objects are {allowed}"]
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
            problems.append(f"{where} lists an object twice: {echo(value)}")
        if len(value) < arg.min_items:
            problems.append(f"{where} needs at least {arg.min_items} objects, got {len(value)}")
        return value, problems
    if arg.kind in ("xyz", "xy"):
        n = 3 if arg.kind == "xyz" else 2
        if not isinstance(value, (list, tuple)) or len(value) != n or not all(is_number(v) for v in value):
            return value, [f"{where} must be a list of {n} numbers (metres), got {echo(value)}"]
        return [float(v) for v in value], []
    if arg.kind == "number":
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                return value, [f"{where} must be a number, got {echo(value)}"]
        if not is_number(value):
            return value, [f"{where} must be a number, got {echo(value)}"]
        low, high = arg.low, arg.high
        if (low is not None and (value <= low if low == 0 else value < low)) or (high is not None and value > high):
            return value, [f"{where} = {echo(value)} is out of range ({'>' if low == 0 else '>='} {low}, <= {high})"]
        return float(value), []
    if arg.kind == "fixture":
        return value, ([] if isinstance(value, str) and value else
                       [f"{where} must name a drawer or lidded box (a string), got {echo(value)}"])
    if arg.kind == "axis":
        if value not in arg.axes:
            return value, [f"{where} must be one of {', '.join(arg.axes)}, got {value!r}"]
        return value, []
    raise AssertionError(arg.kind)
