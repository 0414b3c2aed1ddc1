"""Phrase rules for relational requests and referring expressions: the common forms turned into relational
checks (rvlab.goals.predicates_relational) and selectors (rvlab.goals.selectors) without an LLM call.

"move the green cube 7 cm to the right", "move cube_yellow 6 cm away from the robot", "put cube_blue 8 cm to
the right of cube_green", "place cube_green halfway between cube_blue and cube_yellow", "put the blue cube to
the right of the green one", "put the cylinder closest to cube_blue next to cube_yellow on its left".

Why a grammar and not keyword spotting: a rule that takes part of a sentence verifies the wrong goal without
a word (issue 29). Each form here is matched against the whole request, every object phrase in it must be one
object (a name, a colour and shape, or a referring phrase that picks exactly one object of the start scene),
and a phrase that holds a referring word this grammar cannot read is no object at all, so the request goes to
the model rather than to a guess. The rule writes only names, a distance and a direction; rvlab computes the
point.

API: `reference(phrase, obs)`, `relational_check(text, obs)`, `REFERRING_WORDS`.
"""

from __future__ import annotations

import re
from typing import Any, Callable, Mapping

from rvlab.goals.args import DEFAULT_TOL
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.predicates_relational import BESIDE_GAP
from rvlab.goals.selectors import SelectorError, resolve

__all__ = ["KIND_WORDS", "REFERRING_WORDS", "reference", "relational_check", "length_m", "UNIT_WORDS"]

Obs = Mapping[str, Any]
Resolve = Callable[[str, Obs], "str | None"]

REFERRING_WORDS = re.compile(r"\b(?:nearest|closest|furthest|farthest|leftmost|rightmost|topmost|top|"
                             r"on top|left|right|between|next|beside|near|far|closer|further|farther)\b")
"""Words that make a phrase describe an object by its relation to others: such a phrase is either read whole
by `reference` or is no object (never the object it is measured from)."""

KIND_WORDS = {"cube": "cube", "block": "cube", "cylinder": "cylinder", "object": "object", "one": "object",
              "thing": "object"}
"""A noun for one object -> the selector kind it means (rvlab.goals.selectors.KINDS gives that kind's shape):
the one table of the words a person calls an object by, for the referring phrases and the plain requests."""
_KIND = rf"(?P<kind>{'|'.join(KIND_WORDS)})"
_ROBOT = r"(?:the robot|the robot's base|the base|you|me)"
_SELECTOR_FORMS = (  # "furthest to the left" before "furthest from X": its "the left" is no object
    re.compile(rf"^the (?:(?P<color>[a-z]+) )?{_KIND} (?:that is |which is )?(?P<how>(?:furthest|farthest|most) to the "
               rf"(?:left|right))$"),
    re.compile(rf"^the (?:(?P<color>[a-z]+) )?{_KIND} (?:that is |which is )?(?P<how>nearest|closest|furthest|"
               rf"farthest) (?:to|from) (?P<to>.+)$"),
    re.compile(rf"^the (?P<how>leftmost|rightmost) (?:(?P<color>[a-z]+) )?{_KIND}$"),
    re.compile(rf"^the (?:(?P<color>[a-z]+) )?{_KIND} (?:that is |which is )?(?P<how>on top)$"),
    re.compile(rf"^the (?P<how>top|topmost) (?:(?P<color>[a-z]+) )?{_KIND}$"),
)
_HOW = {**{f"{w} to the {side}": f"{side}most" for w in ("furthest", "farthest", "most") for side in ("left", "right")},
        "nearest": "nearest", "closest": "nearest", "furthest": "furthest", "farthest": "furthest",
        "leftmost": "leftmost", "rightmost": "rightmost", "on top": "top", "top": "top", "topmost": "top"}


def _selector(phrase: str, obs: Obs, plain: Resolve) -> dict[str, Any] | None:
    for form in _SELECTOR_FORMS:  # a colour the scene lacks is the selector's to refuse (goals.selectors)
        m = form.match(phrase)
        if not m:
            continue
        sel: dict[str, Any] = {"select": _HOW[m["how"]], "kind": KIND_WORDS[m["kind"]]}
        if m["color"]:
            sel["color"] = m["color"]
        if "to" in m.groupdict() and m["to"] is not None:
            to = m["to"]
            if re.fullmatch(_ROBOT, to):
                sel["to"] = "robot"
            elif re.fullmatch(r"(?:the )?box", to):
                sel["to"] = "box"
            else:
                name = _plain(to, obs, plain)  # one level: "nearest to the leftmost cube" is the model's
                if name is None:
                    return None
                sel["to"] = name
        return sel
    return None


def reference(phrase: str, obs: Obs, plain: Resolve, seen: list[str] | None = None) -> str | None:
    """One object the phrase names: a referring phrase resolved against the start scene (`obs`), else the
    `plain` resolver's answer (a name, a colour and shape); None when it names no single object, and always
    when it holds a referring word that it does not say whole. A referring phrase resolved is added to `seen`
    ('the cube nearest to cube_yellow = cube_green'), so what the rules picked can be shown."""
    text = " ".join(phrase.strip().lower().split())
    sel = _selector(text, obs, plain)
    if sel is not None:
        try:
            found = resolve(sel, obs)
        except SelectorError:
            return None
        if isinstance(found, str) and seen is not None:
            seen.append(f"{text} = {found}")
        return found if isinstance(found, str) else None
    return _plain(text, obs, plain)


def _plain(text: str, obs: Obs, plain: Resolve) -> str | None:
    """One object said by its own words only (a name, a colour, a kind, articles); anything more is no object."""
    if REFERRING_WORDS.search(text) or not set(re.findall(r"[^ ]+", text)) <= _object_words(obs):
        return None
    return plain(text, obs)


def _object_words(obs: Obs) -> set[str]:
    """The words a phrase naming one object may hold: articles, nouns of kind, the scene's names and colours."""
    objects = obs.get("objects") or {}
    return {"the", "a", "an", *KIND_WORDS} | \
        {n.lower() for n in objects} | {str(o.get("color", "")).lower() for o in objects.values()}


UNIT_WORDS = r"mm|cm|m|millimet(?:re|er)s?|centimet(?:re|er)s?|met(?:re|er)s?"
"""The units a length is typed in (`length_m` reads each), for every rule that reads a length."""
_UNIT = rf"(?P<unit>{UNIT_WORDS})"
_DIST = rf"(?P<n>\d+(?:\.\d+)?)\s*{_UNIT}"
_DIR_OWN = (rf"(?P<dir>(?:to the |towards the |toward the )?(?:left|right)|(?:closer to|nearer to|towards|toward) "
            rf"{_ROBOT}|(?:further from|farther from|away from) {_ROBOT}|along (?:the )?[+-]?[xy](?: axis)?|"
            rf"in the [+-]?[xy] direction)")
_MOVE = r"(?:move|shift|slide|put|place|set)"
_PUT = r"(?:put|place|set|move)"


def length_m(number: str, unit: str) -> float:
    """A length a person typed, in metres ('10', 'cm' -> 0.1; 'millimetres' are mm, not metres)."""
    u = unit.lower()
    scale = 0.001 if u == "mm" or u.startswith("milli") else 0.01 if u.startswith("c") else 1.0
    return round(float(number) * scale, 4)


def _direction(words: str) -> str:
    if words.endswith("left"):
        return "left"
    if words.endswith("right"):
        return "right"
    if re.match(r"(?:closer|nearer|towards|toward)\b", words):
        return "towards_robot"
    if re.match(r"(?:further|farther|away)\b", words):
        return "away_from_robot"
    m = re.search(r"(?<![a-z])([+-]?)([xy])(?![a-z])", words)  # 'along the -y axis', 'in the x direction'
    assert m is not None, words
    return f"{m[1] or '+'}{m[2]}"


_DIR_FROM = (rf"(?P<dir>to the (?:left|right)|(?:towards|toward|closer to|nearer to) the robot|(?:away|further|"
             rf"farther) from the robot|along [+-]?[xy]|in the [+-]?[xy] direction)")
_SIDES = {w: side for side, words in REGISTRY["beside"].phrasing_values["side"].items() for w in words}
"""A side said in the words the beside predicate owns ('on the far side from the robot' -> away_from_robot)."""
_GAP = rf"(?:,? (?P<gn>\d+(?:\.\d+)?)\s*(?P<gunit>{UNIT_WORDS}) between them)?"
_FORMS = (
    ("offset", re.compile(rf"^{_MOVE} (?P<obj>.+?) {_DIST} {_DIR_OWN}$")),
    ("offset_from", re.compile(rf"^{_PUT} (?P<obj>.+?) {_DIST} (?:away )?from (?P<ref>.+?),? {_DIR_FROM}$")),
    ("beside_said", re.compile(rf"^{_PUT} (?P<obj>.+?) (?:right |just |directly )?(?:next to|beside) (?P<ref>.+?),? "
                               rf"(?P<sidew>on (?:its|the) [^,]+?){_GAP}$")),
    ("offset", re.compile(rf"^{_MOVE} (?P<obj>.+?) {_DIR_OWN} by {_DIST}$")),
    ("offset_ref", re.compile(rf"^{_PUT} (?P<obj>.+?) {_DIST} (?:to the )?(?P<side>left|right) of (?P<ref>.+)$")),
    ("between", re.compile(r"^(?:put|place|set|move) (?P<obj>.+?) (?:halfway |midway |right |exactly |in )?"
                           r"between (?P<pair>.+)$")),
    ("between", re.compile(r"^(?:put|place|set|move) (?P<obj>.+?) in the middle (?:between|of) (?P<pair>.+)$")),
    ("fraction", re.compile(r"^(?:put|place|set|move) (?P<obj>.+?) (?P<frac>(?:a|one|two|three) (?:third|quarter|fifth)s?|"
                            r"half|\d{1,2}(?:\.\d+)? ?%) (?:of the way|the way) from (?P<pair>.+)$")),
    ("fraction", re.compile(r"^(?:put|place|set|move) (?P<obj>.+?) (?P<frac>halfway) from (?P<pair>.+)$")),
    ("beside", re.compile(r"^(?:put|place|set|move) (?P<obj>.+?) (?:right |just |directly |immediately )?"
                          r"(?:to the |on the )(?P<side>left|right) of (?P<ref>.+)$")),
    ("beside", re.compile(r"^(?:put|place|set|move) (?P<obj>.+?) (?:right |just |directly )?(?:next to|beside) "
                          r"(?P<ref>.+?),? on (?:the|its) (?P<side>left|right)(?: side| hand side)?$")),
)


_FRACTIONS = {"a": 1, "one": 1, "two": 2, "three": 3, "third": 3, "quarter": 4, "fifth": 5}


def _fraction(words: str) -> float | None:
    """'a third' 1/3, 'two thirds' 2/3, 'three quarters' 0.75, 'half' 0.5, '30 %' 0.3; None past the ends."""
    if words in ("half", "halfway"):
        return 0.5
    if words.endswith("%"):
        f = float(words.rstrip("% ")) / 100
    else:
        count, part = words.split(" ")
        f = _FRACTIONS[count] / _FRACTIONS[part.rstrip("s")]
    return round(f, 4) if 0 < f < 1 else None


def _pair(text: str, obs: Obs, plain: Resolve, seen: list[str], sep: str = " and ") -> tuple[str, str] | None:
    """'A and B' (or 'A to B') split at the one `sep` where both sides are one object each; None if none or
    several."""
    found: dict[tuple[str, str], list[str]] = {}
    for m in re.finditer(re.escape(sep), text):
        said: list[str] = []
        a, b = reference(text[:m.start()], obs, plain, said), reference(text[m.end():], obs, plain, said)
        if a is not None and b is not None:
            found.setdefault((a, b), said)
    if len(found) != 1:
        return None
    (pair, said), = found.items()
    seen += said
    return pair


def _one(kind: str, m: re.Match[str], obs: Obs, plain: Resolve, seen: list[str]) -> dict[str, Any] | None:
    obj = reference(m["obj"], obs, plain, seen)
    if obj is None:
        return None
    if kind == "offset":
        return {"check": "offset", "obj": obj, "d": length_m(m["n"], m["unit"]), "direction": _direction(m["dir"]),
                "tol": DEFAULT_TOL}
    if kind in ("between", "fraction"):
        pair = _pair(m["pair"], obs, plain, seen, " and " if kind == "between" else " to ")
        frac = 0.5 if kind == "between" else _fraction(m["frac"])
        if pair is None or obj in pair or pair[0] == pair[1] or frac is None:
            return None
        return {"check": "between", "obj": obj, "a": pair[0], "b": pair[1], "frac": frac, "tol": DEFAULT_TOL}
    ref = reference(m["ref"], obs, plain, seen)
    if ref is None or ref == obj:
        return None
    if kind in ("offset_ref", "offset_from"):
        direction = m["side"] if kind == "offset_ref" else _direction(m["dir"])
        return {"check": "offset", "obj": obj, "d": length_m(m["n"], m["unit"]), "direction": direction,
                "ref": ref, "tol": DEFAULT_TOL}
    if kind == "beside_said":
        side = _SIDES.get(m["sidew"])
        gap = length_m(m["gn"], m["gunit"]) if m["gn"] else BESIDE_GAP
        return None if side is None else {"check": "beside", "obj": obj, "ref": ref, "side": side, "gap": gap,
                                          "tol": DEFAULT_TOL}
    return {"check": "beside", "obj": obj, "ref": ref, "side": m["side"], "gap": BESIDE_GAP, "tol": DEFAULT_TOL}


def relational_check(text: str, obs: Obs, plain: Resolve, seen: list[str] | None = None) -> dict[str, Any] | None:
    """The relational check of one clause said whole (`text` normalised: lower case, single spaces, no polite
    words, no final stop); None when no form reads all of it, or when two readings disagree (the model's then).
    The object it places rests on the table and the rest stays: the clause composition adds those guards once
    for a whole request (rvlab.goals.phrases.clauses)."""
    readings: list[tuple[dict[str, Any], list[str]]] = []
    for kind, form in _FORMS:
        m = form.match(text)
        if m is None:
            continue
        said: list[str] = []
        check = _one(kind, m, obs, plain, said)
        if check is not None and check not in [r[0] for r in readings]:
            readings.append((check, said))
    if len(readings) != 1:
        return None
    check, said = readings[0]
    if seen is not None:
        seen += said
    return check
