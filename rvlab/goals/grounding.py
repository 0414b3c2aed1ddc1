"""Numbers in a goal derived from words that the words never gave: the model's own arithmetic or invention.

Why: rvlab computes every number of a goal and the model only writes relations, references and the figures a
person said (issue 29; Code as Policies' way). A small model does not keep to that. Measured with
qwen2.5-coder:1.5b on generated phrasings (`rvlab bench words --no-rules`):
- "at x 0.37, y 0.26, z 0.025" became three offsets to the right of "0.37 cm", "0.26 cm" and "0.025 cm";
- a spot at the object's own start ("near_xy" at the position the scene lists) was written next to the row the
  words asked for, so the goal could not hold and the request was refused;
- an offset of "1.5 cm" was added to "put the block farthest from cube_blue inside the box".
A number the words do not hold cannot be what the person meant, so such a check is unasked.

What counts as given: every number written in the words (as a coordinate, or bare as metres or radians), every
length and angle said with its unit (each to the precision it is written to: "26 degrees" is 25.5 to 26.5), a
conventional amount the request prompt states (`CONVENTIONS`: a row's
spacing, a lift's height) and an argument's own default; for a point, also a free table spot the prompt offers or
another object's start x, y (a swap, "where cube_a is"); for a height, an object's start height (resting on the
table). Only lengths, angles and points are judged: a tolerance is nobody's words.

What is done with one (`ground`): an optional argument the words give no figure for is left out, so its default
holds (the 1.5B model wrote a `beside` gap of "0.05 cm" for "right next to", the default 5 cm in the wrong unit);
a check whose required figure is unsaid is dropped when every object it moves is moved by another check of the
reply the words do give (the rest of the reply says what was asked), else named as a problem, so the model is
asked again.

API: `CONVENTIONS`, `Said`, `said_in(text)`, `ungrounded(check, said, obs, spots)`, `ground(checks, text, obs, spots)`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from rvlab.goals.args import UNITS, Arg, is_number, quantity, said_quantity
from rvlab.goals.predicates import REGISTRY, moved_objects
from rvlab.textsafe import echo

__all__ = ["CONVENTIONS", "Figure", "Said", "ground", "said_in", "ungrounded"]

Obs = Mapping[str, Any]

CONVENTIONS: dict[tuple[str, str], float] = {("spacing", "d"): 0.08, ("lifted", "dz"): 0.05}
"""Amounts a request need not say, stated by the request prompt ("a row ... spacing d 8 cm unless the request
says otherwise") and read so by the phrase rules (a lift said without its height)."""

_ROBOT = r"\b(?:robot|robot's|base|me|you)\b"
DIRECTION_WORDS: dict[str, tuple[str, ...]] = {
    "left": (r"\bleft\b",), "right": (r"\bright\b",),
    "towards_robot": (_ROBOT, r"\bin front\b", r"\bfront\b"), "away_from_robot": (_ROBOT, r"\bbehind\b", r"\bback\b"),
    **{f"+{axis}": (rf"(?<![\w.-])\+?{axis}\b",) for axis in "xy"},
    **{f"-{axis}": (rf"(?<![\w.])-{axis}\b",) for axis in "xy"},
}
"""What says a direction of the robot's frame: its side, the robot (for towards / away from it), the axis."""
SAID_DIRECTIONS = {("offset", "direction")}
"""The directions a check must not invent: an offset's (a distance said towards another object, "4 cm further
from the yellow cube", is no offset to the right: measured with qwen2.5-coder:1.5b on generated phrasings).
Beside's side is left out: "next to" says no side, and any side is what was meant."""

SAID_CLOSE = 1e-6  # beyond a said figure's own precision: rvlab's conversion rounds to 9 decimals
SHOWN_CLOSE = 6e-3  # a figure copied from the prompt, which prints spots to 2 decimals and positions to 3

_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+(?:\.\d+)?|\.\d+)(?![\w])")
_UNIT_WORDS = sorted((u for units in UNITS.values() for u in units), key=len, reverse=True)
_QUANTITY = re.compile(r"(?<![\w.])([-+]?(?:\d+(?:\.\d+)?|\.\d+))\s*(" + "|".join(map(re.escape, _UNIT_WORDS))
                       + r")(?![a-z])")


@dataclass(frozen=True)
class Figure:
    """A figure the words give, in the unit it is read in, and half the step of its last digit written ("26
    degrees" is 26 +- 0.5 degrees): a person rounds, and the figure meant is the said one to that precision."""
    value: float
    half_step: float

    def matches(self, value: float, signed: bool = True) -> bool:
        a, b = (value, self.value) if signed else (abs(value), abs(self.value))
        return abs(a - b) <= self.half_step + SAID_CLOSE


@dataclass(frozen=True)
class Said:
    """The figures a request gives: every number as written, and the lengths (metres) and angles (radians) said
    with a unit."""
    numbers: tuple[Figure, ...]
    quantities: Mapping[str, tuple[Figure, ...]]
    text: str = ""  # the words, lower case: where a direction is said

    def has_amount(self, value: float, unit: str) -> bool:
        """A length or an angle the words give: said with its unit, or a bare number read in `unit`."""
        return any(f.matches(value, signed=False) for f in (*self.quantities.get(unit, ()), *self.numbers))

    def has_direction(self, direction: str) -> bool:
        """A direction the words say (`DIRECTION_WORDS`: "left", "towards me", "along -y", ...)."""
        return any(re.search(p, self.text) for p in DIRECTION_WORDS.get(direction, (r"(?!)",)))

    def has_coordinate(self, value: float) -> bool:
        """A coordinate the words give: a number as written, or a length said with its unit."""
        return any(f.matches(value) for f in (*self.numbers, *self.quantities.get("m", ())))


def _figure(written: str, factor: float = 1.0) -> Figure:
    decimals = len(written.split(".", 1)[1]) if "." in written else 0
    return Figure(round(float(written) * factor, 9), 0.5 * 10 ** -decimals * factor)


def said_in(text: str) -> Said:
    """The figures of a request ("move cube_red 10.5 cm left, to x 0.45" -> numbers 10.5, 0.45; lengths 0.105)."""
    lowered = text.lower()
    quantities: dict[str, list[Figure]] = {unit: [] for unit in UNITS}
    for number, word in _QUANTITY.findall(lowered):
        for unit, words in UNITS.items():
            if word in words:
                quantities[unit].append(_figure(number, words[word]))
    numbers = tuple(_figure(n) for n in _NUMBER.findall(lowered))
    return Said(numbers, {u: tuple(v) for u, v in quantities.items()}, lowered)


def _amount(value: Any, unit: str) -> float | None:
    if isinstance(value, str):
        return quantity(value, unit)
    return float(value) if is_number(value) else None


def _near(a: Sequence[float], b: Sequence[float]) -> bool:
    return len(a) >= 2 and len(b) >= 2 and math.hypot(a[0] - b[0], a[1] - b[1]) <= SHOWN_CLOSE


def _point_given(point: Sequence[Any], own: str | None, said: Said, obs: Obs, spots: Sequence[Sequence[float]]
                 ) -> bool:
    """A point whose every figure the words give, or whose x, y is a free spot offered or another object's
    start, with a height the words give or some object's start height."""
    if not all(is_number(v) for v in point):
        return True  # not a point: validation's to name
    xy, z = [float(v) for v in point[:2]], [float(v) for v in point[2:]]
    objects = obs.get("objects") or {}
    starts = {n: [float(v) for v in o.get("position", ())] for n, o in objects.items()}
    heights_ok = all(said.has_coordinate(v) or any(len(p) == 3 and abs(v - p[2]) <= SHOWN_CLOSE
                                                   for p in starts.values()) for v in z)
    if all(said.has_coordinate(v) for v in xy):
        return heights_ok
    shown = [list(s) for s in spots] + [p for n, p in starts.items() if n != own]
    return heights_ok and any(_near(xy, s) for s in shown)


def _unsaid(check: Mapping[str, Any], said: Said, obs: Obs, spots: Sequence[Sequence[float]]) -> list[tuple[Arg, str]]:
    """(argument, `arg = value`) for each length, angle or point of `check` the words do not give."""
    pred = REGISTRY.get(str(check.get("check")))
    if pred is None:
        return []
    own = check.get("obj") if isinstance(check.get("obj"), str) else None
    out = []
    for arg in pred.args:
        value = check.get(arg.name)
        if value is None:
            continue
        if arg.unit:
            amount = _amount(value, arg.unit)
            if amount is None or said.has_amount(amount, arg.unit):
                continue
            conventional = CONVENTIONS.get((pred.name, arg.name), arg.default)
            if is_number(conventional) and abs(amount - conventional) <= SAID_CLOSE:
                continue
            out.append((arg, f"{arg.name} = {echo(said_quantity(amount, arg.unit))}"))
        elif arg.kind in ("xy", "xyz") and isinstance(value, (list, tuple)):
            if not _point_given(value, own, said, obs, spots):
                out.append((arg, f"{arg.name} = {echo([round(float(v), 4) for v in value if is_number(v)])}"))
        elif (pred.name, arg.name) in SAID_DIRECTIONS and isinstance(value, str) and not said.has_direction(value):
            out.append((arg, f"{arg.name} = {echo(value)}"))
    return out


def ungrounded(check: Mapping[str, Any], said: Said, obs: Obs, spots: Sequence[Sequence[float]] = ()
               ) -> list[str]:
    """`arg = value` for each length, angle or point of `check` the words do not give (empty when all are
    given, and for a check that is not one of the registry's: validation names that)."""
    return [text for _, text in _unsaid(check, said, obs, spots)]


def ground(checks: Sequence[Mapping[str, Any]], text: str, obs: Obs, spots: Sequence[Sequence[float]] = ()
           ) -> tuple[list[dict[str, Any]], list[str], list[str]]:
    """(checks kept, one note per mend, problems) for a reply derived from the words `text`. An optional
    argument with a figure the words do not give is left out (the predicate's default holds, as when nothing is
    said); a check whose required figure the words do not give is dropped when every object it moves is moved
    by a check that has none, else it stays and is named in a problem (for the model to be asked again)."""
    said = said_in(text)
    notes: list[str] = []
    written = []
    for c in checks:
        unsaid = _unsaid(c, said, obs, spots)
        optional = [(arg, t) for arg, t in unsaid if not arg.required]
        if optional:
            c = {k: v for k, v in c.items() if k not in {arg.name for arg, _ in optional}}
            notes += [f"left out {c.get('check')}({t}): the request gives no such figure, so the default holds"
                      for _, t in optional]
        written.append((dict(c), [t for arg, t in unsaid if arg.required]))
    given_moves = {o for c, bad in written if not bad for o in moved_objects([c])}
    kept, problems = [], []
    for i, (c, bad) in enumerate(written):
        if not bad:
            kept.append(c)
            continue
        moves = moved_objects([c])
        what = f"{c.get('check')}({', '.join(bad)})"
        if moves and set(moves) <= given_moves:
            notes.append(f"dropped {what}: the request gives no such figure or direction, and its other checks move "
                         f"{', '.join(moves)}")
            continue
        kept.append(c)
        problems.append(f"checks[{i}] {what}: the request gives no such figure or direction; write only the "
                        "figures and directions the request says, and for the rest the relation it says (offset, "
                        "beside, between, closer_to, further_from, swap, in_place_of, in_box, on_top, ...): rvlab "
                        "works out every position")
    return kept, notes, problems
