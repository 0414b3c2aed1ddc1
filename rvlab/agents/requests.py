"""Typed requests: the phrasings a person most often types, turned into checks without an LLM.

"stack the red cube on the green one", "put cube_blue in the box", "move cube_red to 0.5, 0.1", "lift the red
cube by 10 cm", "put cube_yellow and cube_green into the box", "make a tower of every cube": each becomes the
checks a verifier can evaluate, with the objects resolved by name or by colour and shape (only when exactly one
object matches each part). A list of objects ("A, B and C", "the yellow and blue cubes", "all three cubes", "all the
cylinders") is resolved whole or not at all, and goes only to a rule that can hold all of it (into the box, a
tower); a rule never narrows a request to its first object. Any other phrasing is left to the LLM
(`rvlab.agents.curriculum.proposal_from_user_text`, `rvlab.tasks.given`).

API: `resolve_object(phrase, obs)`, `resolve_objects(phrase, obs)`, `checks_from_request(text, obs)`,
`user_task_name(text, completed)`.
"""

from __future__ import annotations

import re
from typing import Any, Iterable, Mapping

from rvlab.agents import checks as ck
from rvlab.agents.phrases_relational import KIND_WORDS, length_m, reference, relational_checks
from rvlab.agents.proposal import slug
from rvlab.goals.selectors import KINDS

Obs = Mapping[str, Any]


def resolve_object(phrase: str, obs: Obs) -> str | None:
    """'cube_red', 'the red cube', 'red' -> an object name, when exactly one object matches. A phrase that
    names two objects ('cube_red cube_blue', 'cube_red the green cube') is none: taking the first would narrow
    the request to it."""
    objects = obs.get("objects") or {}
    text = phrase.strip().lower()
    named = [name for name in objects if re.search(rf"\b{re.escape(name.lower())}\b", text)]
    words = set(re.findall(r"[a-z]+", re.sub(rf"\b{re.escape(named[0].lower())}\b", " ", text) if named else text))
    colours = words & {str(o.get("color", "")).lower() for o in objects.values()}
    shapes = {_SHAPE_WORDS[w] for w in words if w in _SHAPE_WORDS}
    if len(named) > 1 or len(colours) > 1 or len(shapes) > 1:  # two objects said: no one of them
        return None
    if named:  # its name, and maybe its own colour or kind, nothing said of another object
        own = objects[named[0]]
        fits = colours <= {str(own.get("color", "")).lower()} and shapes <= {own.get("shape", "box")}
        return named[0] if fits else None
    matches = [n for n, o in objects.items() if str(o.get("color", "")).lower() in colours]
    if shapes:
        matches = [n for n in matches if objects[n].get("shape", "box") in shapes] or matches
    return matches[0] if len(matches) == 1 else None


_SHAPE_WORDS = {w: shape for w, kind in KIND_WORDS.items() if (shape := KINDS[kind]) is not None}
"""A noun that names one object's shape ('cube' -> the observation's "box"); 'object', 'one' name none."""


_NUMBERS = {"two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8, "both": 2}
_KINDS = {**_SHAPE_WORDS, **{f"{w}s": shape for w, shape in _SHAPE_WORDS.items()}, "objects": None, "things": None}
"""What a plural phrase may count, and the shape each noun means (None: any object)."""


_LIST_WORDS = {"the", "a", "an", "all", "every", "each", "both", "of", "one", "ones", "and", "other"}


def _only_objects(text: str, obs: Obs) -> bool:
    """A phrase that says nothing but which objects ('all four red cubes', 'cube_red, cube_green and the blue
    one'): a list rule must not drop the rest of a request, such as a spot ('... at 0.5, 0.1')."""
    objects = obs.get("objects") or {}
    known = _LIST_WORDS | set(_NUMBERS) | set(_KINDS) | {n.lower() for n in objects} \
        | {str(o.get("color", "")).lower() for o in objects.values()}
    return all(w in known or w.isdigit() for w in re.findall(r"[a-z0-9_]+", text))


def _all_of(text: str, obs: Obs) -> list[str] | None:
    """'all three cubes', 'all the cylinders', 'both cubes', 'every cube': the scene's objects of that kind (and
    colour, when one is named), in scene order; None when the count said is not the count there is."""
    objects = obs.get("objects") or {}
    words = re.findall(r"[a-z]+", text)
    nouns = [w for w in words if w in _KINDS]
    if len(nouns) != 1:
        return None
    shape = _KINDS[nouns[0]]
    colours = {str(o.get("color", "")).lower() for o in objects.values()} & set(words)
    found = [n for n, o in objects.items() if (shape is None or o.get("shape", "box") == shape)
             and (not colours or str(o.get("color", "")).lower() in colours)]
    counts = [_NUMBERS.get(w) or (int(w) if w.isdigit() else None) for w in re.findall(r"[a-z0-9]+", text)]
    said = [c for c in counts if c]
    if len(found) < 2 or (said and said[0] != len(found)):
        return None
    return found


def resolve_objects(phrase: str, obs: Obs, seen: list[str] | None = None) -> list[str] | None:
    """'cube_yellow and cube_green', 'the yellow, red and blue cubes', 'all three cubes' -> every object named, in
    the order given (scene order for 'all'); one object -> a list of one; None unless every part resolves to
    its own object (a rule then leaves the request to the LLM rather than guess)."""
    text = phrase.strip().lower()
    parts = [p for p in re.split(r"\s*,\s*(?:and\s+)?|\s+and\s+", text) if p.strip()]
    plural = bool(re.search(r"\b(?:all|every|both)\b", text))
    if len(parts) == 1 and not plural:
        one = reference(text, obs, resolve_object, seen)  # a referring phrase whole, or one object's words only
        return [one] if one is not None else None
    if not _only_objects(text, obs):
        return None
    if plural:
        return _all_of(text, obs)
    noun = next((w for w in reversed(re.findall(r"[a-z]+", text)) if w in _KINDS), "")
    singular = noun[:-1] if noun.endswith("s") else noun  # 'the yellow and blue cubes': each part is a cube
    names = [resolve_object(p if not singular or re.search(rf"\b{singular}s?\b", p) else f"{p} {singular}", obs)
             for p in parts]
    if None in names or len(set(names)) != len(names):
        return None
    return names  # type: ignore[return-value]


_REQUEST_RULES = (
    ("on_top", re.compile(r"\b(?:stack|put|place|set)\s+(?P<a>.+?)\s+(?:on top of|onto|on)\s+(?P<b>.+)$")),
    ("in_box", re.compile(r"\b(?:put|place|drop|move|set)\s+(?P<a>.+?)\s+(?:into|inside|in)\s+(?:the\s+)?box$")),
    ("near_xy", re.compile(rf"\b(?:move|put|place|set)\s+(?P<a>.+?)\s+(?:to|at)\s+\(?\s*(?P<x>-?\d+(?:\.\d+)?)\s*,\s*"
                           rf"(?P<y>-?\d+(?:\.\d+)?)\s*\)?")),
    ("lifted", re.compile(r"\b(?:lift|raise|pick up)\s+(?P<a>.+?)(?:\s+(?:by\s+)?(?P<dz>\d+(?:\.\d+)?)\s*"
                          r"(?P<unit>cm|mm|m|metres?|meters?|centimetres?|centimeters?)?(?:\s+(?:up|higher))?)?$")),
    ("stack", re.compile(r"\b(?:make|build|form|create|stack)\s+(?:a|one)\s+(?:tower|stack|pile)\s+"
                         r"(?:of|with|from|out of)\s+(?P<a>.+)$")),
    ("stack", re.compile(r"^(?:please\s+)?stack\s+(?P<a>.+?)(?:\s+(?:into|in)\s+(?:a|one)\s+(?:tower|stack|pile))?$")),
)
_MANY = {"in_box", "stack"}
"""The rules whose checks hold a list of objects: each object into the box, a tower bottom first."""


def _rule_checks(kind: str, names: list[str], m: re.Match[str], obs: Obs,
                 seen: list[str]) -> list[dict[str, Any]] | None:
    """The goal checks of one matched rule for its resolved objects; None when the rule cannot hold them."""
    a = names[0]
    if kind == "on_top":
        b = reference(m["b"], obs, resolve_object, seen)
        return None if b is None or b == a else [{"check": "on_top", "a": a, "b": b, "tol": ck.DEFAULT_TOL}]
    if kind == "in_box":
        return [{"check": "in_box", "obj": n, "tol": ck.DEFAULT_TOL} for n in names]
    if kind == "stack":
        return [{"check": "stack", "objs": names, "tol": ck.DEFAULT_TOL}] if len(names) >= 2 else None
    if kind == "near_xy":
        return [{"check": "near_xy", "obj": a, "xy": [float(m["x"]), float(m["y"])], "tol": ck.DEFAULT_TOL},
                {"check": "on_table", "obj": a, "tol": ck.DEFAULT_TOL}]
    return [{"check": "lifted", "obj": a, "dz": length_m(m["dz"], m["unit"] or "m") if m["dz"] else 0.05}]


_POLITE = re.compile(r"^(?:(?:please|now|ok|okay|can you|could you|would you)\s+)*(?P<rest>.*?)(?:\s+please)?$")


def _request_text(text: str) -> str:
    """The request as the rules read it: lower case, single spaces, no polite words around it, no final stop."""
    lowered = " ".join(text.lower().split()).rstrip(".!?").strip()
    m = _POLITE.match(lowered)
    return m["rest"] if m else lowered


def checks_from_request(text: str, obs: Obs, seen: list[str] | None = None) -> list[dict[str, Any]] | None:
    """Checks for the phrasings a person most often types; None when the request is not one of them. Every
    object the request names is in the checks: a list goes only to a rule that holds a list (_MANY). A rule
    reads the whole request or nothing (a match that leaves words before or after it is no match), and a
    referring phrase is read whole or not at all (rvlab.agents.phrases_relational); each one the rules read is
    added to `seen` ('the cube nearest to cube_yellow = cube_green')."""
    lowered = _request_text(text)
    relational = relational_checks(lowered, obs, resolve_object, seen)
    if relational is not None:
        return relational
    for kind, pattern in _REQUEST_RULES:
        m = pattern.search(lowered)
        if not m or m.start() != 0 or m.end() != len(lowered):
            continue
        said: list[str] = []
        names = resolve_objects(m["a"], obs, said)
        if names is None or (len(names) > 1 and kind not in _MANY):
            continue
        checks = _rule_checks(kind, names, m, obs, said)
        if checks is None:
            continue
        if seen is not None:
            seen += said
        others = [n for n in obs.get("objects") or {} if n not in names]
        if others and kind != "lifted":
            checks.append({"check": "unchanged", "except": names, "tol": ck.DEFAULT_TOL})
        return checks
    return None


def user_task_name(text: str, completed: Iterable[str]) -> str:
    """`user_<first words>` for a typed task, numbered when that name was already completed."""
    words = [w for w in slug(text).split("_") if w and w not in ("the", "a", "an", "please")][:5]
    base = ("user_" + "_".join(words))[:50].rstrip("_") if words else "user_task"
    done = {c.lower() for c in completed}
    name, n = base, 2
    while name in done:
        name, n = f"{base}_{n}", n + 1
    return name
