"""Typed requests: the phrasings a person most often types, turned into checks without an LLM.

"stack the red cube on the green one", "put cube_blue in the box", "move cube_red to 0.5, 0.1", "lift the red
cube by 10 cm", "put cube_yellow and cube_green into the box", "make a tower of every cube": each becomes the
checks a verifier can evaluate, with the objects resolved by name or by colour and shape (only when exactly one
object matches each part). A list of objects ("A, B and C", "the yellow and blue cubes", "all three cubes", "all the
cylinders") is resolved whole or not at all, and goes only to a rule that can hold all of it (into the box, a
tower); a rule never narrows a request to its first object. A request of several clauses ("put cube_red in the
box, then set cube_blue down on cube_green") is read clause by clause (rvlab.goals.phrases.clauses), every
clause by a rule or none. Any other phrasing is left to the LLM (`rvlab.agents.words.proposal_from_user_text`,
`rvlab.tasks.given`).

API: `resolve_object(phrase, obs)`, `resolve_objects(phrase, obs)`, `read_clause(text, obs)`, `checks_from_request(text, obs)`.
"""

from __future__ import annotations

import itertools
import math
import re
from typing import Any, Mapping

from rvlab.goals import vocabulary as ck
from rvlab.goals.grounding import CONVENTIONS
from rvlab.goals.phrases.clauses import (NEUTRAL, PRONOUN, Clause, compose_request, read_request, referents,
                                         request_text, strong_pieces, with_referent)
from rvlab.goals.phrases.order import kept_clause, ordered_tower
from rvlab.goals.phrases.relational import KIND_WORDS, UNIT_WORDS, length_m, reference, relational_check
from rvlab.goals.phrases.templates import template_clause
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
    """'cube_yellow and cube_green', 'the yellow, red and blue cubes', 'all three cubes', 'cube_red and the cube
    nearest to the box' -> every object named, in the order given (scene order for 'all'); one object -> a list
    of one; None unless every part resolves to its own object (a rule then leaves the request to the LLM rather
    than guess)."""
    text = phrase.strip().lower()
    parts = [p for p in re.split(r"\s*,\s*(?:and\s+)?|\s+and\s+", text) if p.strip()]
    plural = bool(re.search(r"\b(?:all|every|both)\b", text))
    if len(parts) == 1 and not plural:
        one = reference(text, obs, resolve_object, seen)  # a referring phrase whole, or one object's words only
        return [one] if one is not None else None
    if not _only_objects(text, obs):
        return None if plural else _each_referred(parts, obs, seen)
    if plural:
        return _all_of(text, obs)
    noun = next((w for w in reversed(re.findall(r"[a-z]+", text)) if w in _KINDS), "")
    singular = noun[:-1] if noun.endswith("s") else noun  # 'the yellow and blue cubes': each part is a cube
    names = [resolve_object(p if not singular or _names_one(p, obs) else f"{p} {singular}", obs) for p in parts]
    if None in names or len(set(names)) != len(names):
        return None
    return names  # type: ignore[return-value]


def _names_one(part: str, obs: Obs) -> bool:
    """A part that holds an object's own name or a noun of its own ('cylinder_white' in 'cylinder_white and
    cube_blue', 'the green block' in 'the green block and the white cylinder'): it takes no noun from the rest
    of the list, which 'the yellow and blue cubes' gives its bare colours."""
    return bool(set(re.findall(r"[a-z]+", part)) & set(_KINDS)) or \
        any(re.search(rf"\b{re.escape(n.lower())}\b", part) for n in obs.get("objects") or {})


def _each_referred(parts: list[str], obs: Obs, seen: list[str] | None) -> list[str] | None:
    """A list whose parts are each one object, some of them by a referring phrase read whole ('cube_red and the
    leftmost cylinder'); None unless every part is its own object."""
    said: list[str] = []
    names = [reference(p, obs, resolve_object, said) for p in parts]
    if None in names or len(set(names)) != len(names):
        return None
    if seen is not None:
        seen.extend(said)
    return names  # type: ignore[return-value]


_OBJ = r"(?P<a>.+?)"
_NUM = r"-?\d+(?:\.\d+)?"
_POINT = (rf"\(?\s*(?:x\s*=?\s*)?(?P<x>{_NUM})\s*,\s*(?:y\s*=?\s*)?(?P<y>{_NUM})"
          rf"(?:\s*,\s*(?:z\s*=?\s*)?(?P<z>{_NUM}))?\s*\)?")
_DZ = rf"(?P<dz>\d+(?:\.\d+)?)\s*(?P<unit>{UNIT_WORDS})?"
_BOX = r"(?:into|inside|in)\s+(?:the\s+)?box"
_TOWER = r"(?:a|one)\s+(?:tower|stack|pile)"
_REQUEST_RULES = (
    ("on_top", re.compile(rf"^(?:stack|put|place|set|lay)\s+{_OBJ}\s+(?:down\s+)?(?:on top of|onto|on)\s+(?P<b>.+)$")),
    ("on_table", re.compile(rf"^(?:put|place|set|lay|leave)\s+{_OBJ}\s+(?:down\s+|back\s+)?on the table$")),
    ("on_table", re.compile(rf"^{_OBJ}\s+(?:rests?|should rest|stays?|should stay|ends? up|should end up|should be)"
                            r"\s+on the table$")),
    ("in_box", re.compile(rf"^(?:put|place|drop|move|set)\s+{_OBJ}\s+{_BOX}$")),
    ("in_box", re.compile(rf"^{_OBJ}\s+(?:goes|go|should go|belongs?|ends? up|should end up)\s+{_BOX}$")),
    ("point", re.compile(rf"^(?:move|put|place|set)\s+{_OBJ}\s+(?:to|at)\s+(?:the\s+(?:spot|point|position)\s+)?"
                         rf"{_POINT}$")),
    ("point", re.compile(rf"^(?:move|put|place|set)\s+{_OBJ}\s+so that its (?:centre|center) is at\s+{_POINT}$")),
    ("point", re.compile(rf"^{_OBJ}\s+(?:goes|should go)\s+to\s+(?:the\s+spot\s+)?{_POINT}$")),
    ("lifted", re.compile(rf"^(?:lift|raise|pick up)\s+{_OBJ}(?:\s+(?:by\s+)?(?:at least\s+)?{_DZ}"
                          r"(?:\s+(?:up|higher))?)?$")),
    ("lifted", re.compile(rf"^{_OBJ}\s+should end up (?:at least\s+)?{_DZ} higher than it start(?:s|ed)$")),
    ("height_of", re.compile(rf"^(?:hold|keep)\s+{_OBJ}\s+with its (?:centre|center) {_DZ} above the table$")),
    ("height_of", re.compile(rf"^{_OBJ}\s+should end (?:up )?with its (?:centre|center) {_DZ} above the table$")),
    ("stack", re.compile(rf"^(?:make|build|form|create|stack)\s+{_TOWER}\s+(?:of|with|from|out of)\s+{_OBJ}$")),
    ("stack", re.compile(rf"^(?:stack|pile)\s+{_OBJ}(?:\s+(?:up\s+)?(?:into|in|as)\s+{_TOWER})?$")),
)
_MANY = {"in_box", "stack", "on_table"}
"""The rules whose checks hold a list of objects: each object into the box or on the table, a tower bottom
first."""


def _rule_clause(kind: str, names: list[str], m: re.Match[str], obs: Obs, seen: list[str]) -> Clause | None:
    """What one matched rule says of its resolved objects; None when the rule cannot hold them."""
    a, tol = names[0], ck.DEFAULT_TOL
    keeps = kind not in NEUTRAL
    if kind == "on_top":
        b = reference(m["b"], obs, resolve_object, seen)
        return None if b is None or b == a else Clause(({"check": "on_top", "a": a, "b": b, "tol": tol},), (), keeps)
    if kind in ("in_box", "on_table"):
        return Clause(tuple({"check": kind, "obj": n, "tol": tol} for n in names), (), keeps)
    if kind == "stack":
        return Clause(({"check": "stack", "objs": names, "tol": tol},), (), keeps) if len(names) >= 2 else None
    if kind == "point":
        x, y = float(m["x"]), float(m["y"])
        if m["z"] is not None:
            return Clause(({"check": "at", "obj": a, "xyz": [x, y, float(m["z"])], "tol": tol},), (), keeps)
        return Clause(({"check": "near_xy", "obj": a, "xy": [x, y], "tol": tol},), (a,), keeps)
    dz = length_m(m["dz"], m["unit"] or "m") if m["dz"] else CONVENTIONS[("lifted", "dz")]
    if kind == "height_of":
        return Clause(({"check": "height_of", "obj": a, "z": dz, "tol": tol},), (), keeps)
    return Clause(({"check": "lifted", "obj": a, "dz": dz},), (), keeps)


def _plain_clause(text: str, obs: Obs, only: str | None = None) -> Clause | None:
    """One clause read by the table of rules (`only`: by the rules of that kind), its referring phrases kept."""
    for kind, pattern in _REQUEST_RULES:
        m = pattern.fullmatch(text)
        if not m or (only is not None and kind != only):
            continue
        said: list[str] = []
        names = resolve_objects(m["a"], obs, said)
        if names is None or (len(names) > 1 and kind not in _MANY):
            continue
        found = _rule_clause(kind, names, m, obs, said)
        if found is not None:
            return Clause(found.checks, found.table, found.keeps_rest, said=tuple(said))
    return None


TAKE_FIRST = re.compile(r"^(?:pick up|pick|grab|take|get|lift up)\s+(?P<obj>.+?)\s+and\s+(?:then\s+)?"
                        r"(?P<rest>.*\b(?:it|its)\b.*)$")
"""A clause that first takes an object and then says what to do with "it" ("pick up the red cube and put it in
the box", "grab cube_blue and stack it on the green one"): the taking is no goal of its own, and "it" is the
object taken."""


def read_clause(text: str, obs: Obs) -> Clause | None:
    """One clause (normalised by clauses.request_text) read whole by exactly one kind of rule: a relation
    (relational), a tower with its order said (order), what stays (order), the table above, or else a
    predicate's own wording (templates); None otherwise. A clause that takes an object first (`TAKE_FIRST`)
    is read as what it does with the object, when the object taken is one object."""
    taken = TAKE_FIRST.match(text)
    if taken is not None:
        obj = reference(taken["obj"], obs, resolve_object)
        return None if obj is None else read_clause(with_referent(taken["rest"], obj), obs)
    said: list[str] = []
    relation = relational_check(text, obs, resolve_object, said)
    if relation is not None:
        return Clause((relation,), (relation["obj"],), True, said=tuple(said))
    ordered = ordered_tower(text, obs, lambda body: _plain_clause(body, obs, "stack"),
                            lambda phrase: reference(phrase, obs, resolve_object))
    if ordered is not None:
        return ordered
    return kept_clause(text, obs, resolve_objects) or _plain_clause(text, obs) or \
        template_clause(text, obs, lambda phrase, seen: reference(phrase, obs, resolve_object, seen),
                        lambda phrase, seen: resolve_objects(phrase, obs, seen))


def checks_from_request(text: str, obs: Obs, seen: list[str] | None = None) -> list[dict[str, Any]] | None:
    """Checks for the phrasings a person most often types, in one clause or several ("put cube_red in the box,
    then move the green cube 5 cm to the left"); None when the request is not made only of them. Every object
    a clause names is in its checks: a list goes only to a rule that holds a list (_MANY). A rule reads a whole
    clause or nothing, every word of the request belongs to a clause read (clauses), and a referring
    phrase is read whole or not at all (relational); each one read is added to `seen` ('the cube
    nearest to cube_yellow = cube_green'). A later piece's "it" is read as the one object of the piece before
    that makes the request read (`referred_back`)."""
    text = request_text(text)
    found = compose_request(text, obs, read_clause, seen)
    if found is None:
        goals = {}
        for variant in referred_back(text, obs):
            said: list[str] = []
            checks = compose_request(variant, obs, read_clause, said)
            if checks is not None:
                goals.setdefault(repr(checks), (checks, said))
        if len(goals) == 1:
            (found, said), = goals.values()
            if seen is not None:
                seen += [s for s in said if s not in seen]
    return found


MAX_REFERRING = 3
"""Pieces with a pronoun past which a request is left to the model (each multiplies the readings tried)."""
MAX_VARIANTS = 12
"""Readings of one request with its pronouns resolved, past which it is left to the model: each is a whole
request read again."""


def referred_back(text: str, obs: Obs) -> list[str]:
    """The request said with each later piece's "it" as one object the piece before it named, every way ("put
    cube_red in the box, then put cube_blue where it was" -> "... then put cube_blue where cube_red was"), or as
    it is; [] when no later piece refers back, or too many do."""
    pieces = strong_pieces(text)
    referring = [i for i, p in enumerate(pieces) if i and PRONOUN.search(p)]
    if not referring or len(referring) > MAX_REFERRING:
        return []
    options: list[list[str]] = []
    for i, piece in enumerate(pieces):
        if i not in referring or read_request(piece, obs, read_clause) is not None:
            options.append([piece])  # a pronoun of the piece's own ("apart along it", "where it is")
            continue
        before = read_request(pieces[i - 1], obs, read_clause)
        named = referents([c for clause in before or () for c in clause.checks])
        options.append([piece] + [with_referent(piece, n) for n in named])
    if math.prod(len(o) for o in options) > MAX_VARIANTS:
        return []
    return [". ".join(choice) for choice in itertools.product(*options)][1:]  # the first is the request as it is
