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

__all__ = ["Arg", "DEFAULT_TOL", "MAX_TOL", "UNITS", "check_arg", "is_number", "quantity", "quantity_pattern",
           "resolve_name", "said_quantity"]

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
    unit: str = ""  # numbers: "m" (a length) or "rad" (an angle): the value may be written with a unit of that kind
    box: bool = False  # an object that may also be the box (a place measured from, never one that moves)


UNITS: dict[str, dict[str, float]] = {
    "m": {"m": 1.0, "metre": 1.0, "metres": 1.0, "meter": 1.0, "meters": 1.0,
          "cm": 0.01, "centimetre": 0.01, "centimetres": 0.01, "centimeter": 0.01, "centimeters": 0.01,
          "mm": 0.001, "millimetre": 0.001, "millimetres": 0.001, "millimeter": 0.001, "millimeters": 0.001},
    "rad": {"rad": 1.0, "radian": 1.0, "radians": 1.0,
            "deg": math.pi / 180, "degree": math.pi / 180, "degrees": math.pi / 180, "°": math.pi / 180},
}
"""The units a quantity may be written in, by the unit a predicate reads it in, and each one's factor.

Why: a person says "10.5 cm" or "90 degrees", and a small model copies the number as it reads it (10.5 for
"10.5 cm": measured with qwen2.5-coder:1.5b, 6 of 16 generated phrasings refused for it, unchanged after two
re-asks naming the range). Writing the quantity with its unit leaves the conversion to rvlab, as every other
number in a goal is (Code as Policies' way: the model names, rvlab computes)."""

_SHORT_UNITS = {"m": ("cm", "mm", "m"), "rad": ("deg", "rad")}  # the forms the schema's pattern offers
_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+))\s*([a-z°]+)\s*$")


def quantity(text: str, unit: str) -> float | None:
    """`text` ("10.5 cm", "90 degrees", "0.3m") in `unit` (10.5 cm -> 0.105 for "m"), or None when it is no
    number with a unit of that kind."""
    found = _QUANTITY.match(text.lower()) if unit in UNITS else None
    factor = UNITS[unit].get(found.group(2)) if found else None
    return None if factor is None else round(float(found.group(1)) * factor, 9)  # 10.1 cm is 0.101, not 0.10099..


def said_quantity(value: float, unit: str) -> str:
    """A quantity in `unit` written as a person says it, the way `quantity` reads it back: 0.105 m -> "10.5 cm",
    1.5708 rad -> "90 deg" (for examples shown to a model held to `quantity_pattern`)."""
    if unit == "m":
        return f"{round(value * 100, 2):g} cm"
    return f"{round(math.degrees(value), 2):g} deg"


QUANTITY_DIGITS = 4
"""Digits a quantity may have before and after its point in the request schema: "1000 mm", "0.4191 m", "10.5 cm"
fit. Unbounded, the 1.5B model wrote "0.0100000000000000150000..." for a gap until the reply's 800-token limit,
which left no JSON (the phrasings recording, 3 of 3 asks of one request)."""


def quantity_pattern(unit: str) -> str:
    """The JSON-schema pattern of a quantity written with its unit ("10.5 cm", "90 deg"), for constrained
    decoding: the short forms only, so the grammar stays small (`quantity` reads the long ones too), and at most
    QUANTITY_DIGITS digits each side of the point, so a number cannot run on."""
    sign = "-?" if unit == "rad" else ""
    n = QUANTITY_DIGITS
    return f"^{sign}[0-9]{{1,{n}}}(\\.[0-9]{{1,{n}}})? ?({'|'.join(_SHORT_UNITS[unit])})$"


def tol_arg() -> Arg:
    """The optional tolerance every positional predicate takes (1 cm by default, at most 5 cm)."""
    return Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)  # no unit: nobody says a tolerance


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


def _length_hint(value: Any) -> str:
    """Said after a length out of range: the number a small model copies from "10.5 cm" is out of range as
    metres. Lengths only: an angle's message stays as recorded replays (the workshop ladder) hold it."""
    said = echo(value)
    if len(said) > 12:  # no length anyone says: the message stays short (it is prompt text on a re-ask)
        return ""
    return (f'; a bare number is metres: write the length with its unit as the request gives it, "{said} cm" or '
            f'"{said} mm"')


def _with_unit(arg: Arg) -> str:
    return {"m": ' (metres) or a length with its unit, as "3 cm"',
            "rad": ' (radians) or an angle with its unit, as "90 deg"'}.get(arg.unit, "")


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
            written = quantity(value, arg.unit)
            try:
                value = float(value) if written is None else written
            except ValueError:
                return value, [f"{where} must be a number{_with_unit(arg)}, got {echo(value)}"]
        if not is_number(value):
            return value, [f"{where} must be a number{_with_unit(arg)}, got {echo(value)}"]
        low, high = arg.low, arg.high
        if (low is not None and (value <= low if low == 0 else value < low)) or (high is not None and value > high):
            return value, [f"{where} = {echo(value)} is out of range ({'>' if low == 0 else '>='} {low}, <= {high})"
                           + (_length_hint(value) if arg.unit == "m" else "")]
        return float(value), []
    if arg.kind == "fixture":
        return value, ([] if isinstance(value, str) and value else
                       [f"{where} must name a drawer or lidded box (a string), got {echo(value)}"])
    if arg.kind == "axis":
        if value not in arg.axes:
            return value, [f"{where} must be one of {', '.join(arg.axes)}, got {value!r}"]
        return value, []
    raise AssertionError(arg.kind)
