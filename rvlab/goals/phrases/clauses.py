"""A request of several clauses read by the phrase rules: split at the connectives a person uses, each clause
read on its own, the checks joined into one goal, or the whole request left to the model.

"put cube_red in the box, then move the green cube 5 cm to the left and leave cube_blue alone": three clauses,
each one a rule reads (rvlab.goals.phrases.requests), joined into one goal with one `unchanged` guard for the objects
no clause moves.

Why all or nothing: a rule that reads the first clause and drops the rest verifies the wrong goal without a word
(issue 29), so every word of the request must belong to a clause a rule reads. Why the cuts are searched, not
fixed: "and" joins two verb phrases ("... in the box and lift cube_blue") but also the objects of one ("put
cube_red and cube_blue in the box"), and a comma ends a clause but also sits inside one ("stack A and B into a
tower, A at the bottom"); so every way to cut the request at its connectives is tried, a cut counts only when
each piece is a whole clause some rule reads, and two cuttings that mean different goals leave the request to
the model. Clauses that contradict (one object put in two places) are refused whole by the goal solver's own
satisfiability check (rvlab.goals.solver.conflict), never by a second one written here.

Why a request is also cut at its strong connectives alone (`strong_pieces`): a request the rules do not read
whole is derived piece by piece (rvlab.agents.words), each piece a rule reads taken from the rules and only the
others asked of the model, and the guards built here for all of them, so the model writes what a piece says and
never the "everything else stays" of the whole. A sentence's end, a semicolon and "then" end a clause in every
request; a bare "and" or comma may join a list, so they cut only where a rule reads both sides.

Why a pronoun is resolved across pieces and nowhere else: each piece is read on its own (by a rule or the model),
so "then put cube_blue where it was" would lose what "it" is. A later piece that holds "it" and is not read as it
is, is read with each object the piece before it named in the pronoun's place (`referents`, `with_referent`):
the rules take the one that reads ("shut it" after "put cube_red in the drawer" is the drawer, "where it was"
the cube), and the model is asked with it only where the piece before named one object. Inside one piece a
pronoun stays ("keep cube_blue where it is" is read as it is).

API: `Clause`, `NEUTRAL`, `PRONOUN`, `keeps_rest(checks)`, `written_clause(checks)`, `request_text(text)`,
`cut_points(text)`, `strong_pieces(text)`, `referents(checks)`, `with_referent(piece, referent)`, `read_request(text, obs, read_clause,
seen)`, `compose_request(text, obs, read_clause, seen)`, `joined(clauses, obs)`.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Mapping, Sequence

from rvlab.goals import vocabulary as ck
from rvlab.goals.args import DEFAULT_TOL
from rvlab.goals.goal import known_objects
from rvlab.goals.predicates import REGISTRY, moved_objects, rest_places
from rvlab.goals.solver import conflict

__all__ = ["Clause", "MAX_CUTS", "MAX_READINGS", "NEUTRAL", "PRONOUN", "compose_request", "cut_points", "joined",
           "keeps_rest", "read_request", "referents", "request_text", "strong_pieces", "with_referent",
           "written_clause"]

Obs = Mapping[str, Any]


@dataclass(frozen=True)
class Clause:
    """What a rule read in one clause: the checks it says, and what the rules' convention adds around them (an
    object put at a spot of the table rests on it; everything the request does not move stays), so that the
    guards are built once for the whole request rather than once per clause."""
    checks: tuple[dict[str, Any], ...]
    table: tuple[str, ...] = ()  # objects a spot said without a height puts on the table (unless said otherwise)
    keeps_rest: bool = False  # the rule's convention: the objects the request does not move stay
    rest_except: tuple[str, ...] | None = None  # "everything but X stays": what it lets move; () "everything else"
    said: tuple[str, ...] = ()  # the referring phrases the clause resolved ('the cube nearest to X = cube_red')


ReadClause = Callable[[str, Obs], "Clause | None"]

NEUTRAL = frozenset({"lifted", "height_of", "on_table"})
"""The predicates whose clause does not add "everything else stays" (a lift alone leaves the scene's other
objects free, as it always has); another clause of the request may. One table for every rule and for the
clauses the model writes."""


def keeps_rest(checks: Sequence[Mapping[str, Any]]) -> bool:
    """The convention for a clause of these checks: the objects the request does not move stay, when one of its
    checks is a goal (it moves something) not in NEUTRAL."""
    return any(c.get("check") not in NEUTRAL and getattr(REGISTRY.get(str(c.get("check"))), "goal", False)
               for c in checks)


def written_clause(checks: Sequence[Mapping[str, Any]], said: Sequence[str] = ()) -> Clause:
    """A clause whose checks were written, not read by a rule (the model's, for a piece of a request): what it
    says, without an `unchanged` that lets objects move (`except`: the guard is `joined`'s to build, from what
    every clause moves); an `unchanged` of named objects ("leave A alone") is kept as said."""
    kept = tuple(dict(c) for c in checks if not (c.get("check") == "unchanged" and "except" in c))
    return Clause(kept, (), keeps_rest(kept), said=tuple(said))

MAX_READINGS = 16
"""Cuttings of one request that each read whole, past which it is left to the model (a request that reads so
many ways is no request a rule can be sure of)."""

MAX_CUTS = 40
"""Connectives in one request past which it is left to the model: every span between two of them is read, so
the work grows with their square (a request of 1,000 commas took 100 s), and no request a person types as
clauses has so many (900 generated phrasings of up to 400 characters have at most 19)."""

_LEAD = re.compile(r"^(?:(?:please|now|ok|okay|so|and|also|then|can you|could you|would you|will you|"
                   r"i'd like you to|i would like you to|i want you to|i need you to|i want|i'd like|"
                   r"i would like)\s+)+")
_TAIL = re.compile(r"(?:,?\s+(?:please|thanks|thank you))+$")


def request_text(text: str) -> str:
    """A request or clause as the rules read it: lower case, single spaces, no final stop, no polite or framing
    words before it ("please", "could you", "I'd like you to", "now") nor after it ("please", "thanks")."""
    lowered = " ".join(text.lower().replace("\u2019", "'").split()).rstrip(".!?").strip()
    lowered = _TAIL.sub("", _LEAD.sub("", lowered)).rstrip(",.!? ").strip()
    return lowered


_CUTS = (
    re.compile(r"\s*[,;.]?\s+(?:and then|then|after that|afterwards|next|finally|and finally)\b,?\s+"),
    re.compile(r"\s*[,;]\s*(?:and\s+)?"),
    re.compile(r"\.\s+"),
    re.compile(r"\s+and\s+"),
)
"""Where a clause may end: a word connective ("and then", ", then", "after that"), a comma or semicolon (with or
without "and"), the end of a sentence, a bare "and". A decimal point is no cut (a sentence's stop has a space
after it)."""


def cut_points(text: str) -> list[tuple[int, int]]:
    """Every (start, end) span of `text` that a connective covers, each once, in order of start."""
    spans = {(m.start(), m.end()) for form in _CUTS for m in form.finditer(text) if 0 < m.start() and m.end() < len(text)}
    return sorted(spans)


_STRONG = (
    re.compile(r"\s*[,;.]\s*(?:and\s+)?(?:then|after that|afterwards|next|finally)\b,?\s+"),
    re.compile(r"\s+(?:and\s+)?(?:then|after that|afterwards)\b,?\s+"),
    re.compile(r"\s*;\s*(?:and\s+)?"),
    _CUTS[2],
)
"""The connectives that end a clause wherever they stand: "then" and its kin after a comma, semicolon or stop,
"then", "after that" and "afterwards" alone, a semicolon, a sentence's end. "next" and "finally" end a clause
only after a mark: alone they sit inside one ("put cube_a right next to cube_b")."""


def strong_pieces(text: str) -> list[str]:
    """`text` (as `request_text` gives it) cut at its strong connectives, each piece as `request_text` gives it;
    one piece when it has none."""
    spans = sorted({(m.start(), m.end()) for form in _STRONG for m in form.finditer(text)
                    if 0 < m.start() and m.end() < len(text)})
    pieces, start = [], 0
    for cut_start, cut_end in spans:
        if cut_start < start:  # inside a connective already cut at ("and then" holds "then")
            continue
        pieces.append(text[start:cut_start])
        start = cut_end
    pieces.append(text[start:])
    return [p for p in (request_text(x) for x in pieces) if p]


PRONOUN = re.compile(r"\b(it|its)\b")
"""A word by which a later piece of a request may refer back to an object the piece before it named ("put cube_red
in the box, then put cube_blue where it was"; "..., then lift it"; "put cube_red in the drawer, then shut it")."""


def with_referent(piece: str, referent: str) -> str:
    """`piece` with its first "it" / "its" said as `referent` ("it" -> "cube_red", "its" -> "cube_red's"); a
    later one is the piece's own ("order it and cube_blue by increasing x, ... apart along it")."""
    return PRONOUN.sub(lambda m: referent if m.group(1) == "it" else f"{referent}'s", piece, count=1)


def referents(checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """What a later piece's "it" may stand for: every object and fixture the checks name, as a phrase names it
    (a movable object by its name, a drawer or lidded box as "the NAME"), each once, in order; never the box,
    which a check names without an argument."""
    out: list[str] = []
    for c in checks:
        pred = REGISTRY.get(str(c.get("check")))
        for arg in pred.args if pred is not None else ():
            if arg.kind not in ("object", "objects", "object_or_objects", "fixture"):
                continue
            value = c.get(arg.name)
            for name in value if isinstance(value, list) else [value]:
                said = f"the {name}" if arg.kind == "fixture" else name
                if isinstance(name, str) and name != "box" and said not in out:
                    out.append(said)
    return out


def compose_request(text: str, obs: Obs, read_clause: ReadClause, seen: list[str] | None = None
                    ) -> list[dict[str, Any]] | None:
    """The checks of a whole request (`text` as `request_text` gives it): the one goal every cutting of it into
    clauses that each read gives (a single clause is one such cutting), with the guards built once; None when
    no cutting reads whole, two mean different goals, or the clauses contradict."""
    reading = read_request(text, obs, read_clause, seen)
    return None if reading is None else joined(reading, obs)


def read_request(text: str, obs: Obs, read_clause: ReadClause, seen: list[str] | None = None
                 ) -> tuple[Clause, ...] | None:
    """The clauses of `compose_request`'s one goal (a cutting that gives it), for a caller that joins them with
    clauses of its own; None as there. Each referring phrase read is added to `seen`."""
    spans = cut_points(text)
    if len(spans) > MAX_CUTS:
        return None

    @lru_cache(maxsize=None)
    def clause(start: int, end: int) -> Clause | None:
        piece = request_text(text[start:end])
        return read_clause(piece, obs) if piece else None

    @lru_cache(maxsize=None)
    def readings(start: int) -> tuple[tuple[Clause, ...], ...] | None:
        """Every way to read text[start:] as clauses; None once there are more than MAX_READINGS."""
        out: list[tuple[Clause, ...]] = []
        whole = clause(start, len(text))
        if whole is not None:
            out.append((whole,))
        for cut_start, cut_end in spans:
            if cut_start <= start:
                continue
            head = clause(start, cut_start)
            if head is None:
                continue
            rest = readings(cut_end)
            if rest is None:
                return None
            out += [(head, *r) for r in rest]
            if len(out) > MAX_READINGS:
                return None
        return tuple(out)

    found = readings(0)
    if not found:
        return None
    goals: dict[str, tuple[list[dict[str, Any]], tuple[Clause, ...]]] = {}
    for reading in found:
        checks = joined(reading, obs)
        if checks is None:
            return None  # a cutting whose clauses contradict: the request is not one a rule can be sure of
        goals.setdefault(json.dumps(checks, sort_keys=True), (checks, reading))
    if len(goals) != 1:
        return None  # two cuttings, two goals: the model's
    (_, reading), = goals.values()
    if seen is not None:
        seen += [s for c in reading for s in c.said if s not in seen]
    return reading


def joined(clauses: Sequence[Clause], obs: Obs) -> list[dict[str, Any]] | None:
    """One goal from the clauses: what each says, in order (each check once); an object a spot puts on the table
    rests there unless another clause rests it elsewhere (on an object, in the box, raised); one `unchanged`:
    "everything but X stays" as said (a tower's bottom, say, moved by no one, stays), else, when a clause's rule
    keeps the rest or the request says "everything else stays", everything no clause moves. None when the
    request says no change, says two different "everything but", or (several clauses) the goal solver proves
    the clauses cannot hold together: an object kept and moved, one object put in two places."""
    said: list[dict[str, Any]] = []
    for c in clauses:
        said += [dict(x) for x in c.checks if dict(x) not in said]
    moved = moved_objects(said)
    if not moved:
        return None  # only guards ("leave cube_red alone"): no task a rule should set
    elsewhere = set(rest_places([x for x in said if x["check"] != "on_table"]))
    for c in clauses:
        for obj in c.table:
            rest = {"check": "on_table", "obj": obj, "tol": DEFAULT_TOL}
            if obj not in elsewhere and rest not in said:
                said.append(rest)
    excepts = {c.rest_except for c in clauses if c.rest_except}
    if len(excepts) > 1:
        return None
    free = list(next(iter(excepts))) if excepts else list(moved)
    others = [n for n in obs.get("objects") or {} if n not in free]
    if others and any(c.keeps_rest or c.rest_except is not None for c in clauses):
        # a keep the guard holds is said once, by the guard
        said = [x for x in said if not (x["check"] == "unchanged" and set(x.get("objs") or []) <= set(others))]
        said.append({"check": "unchanged", "except": free, "tol": DEFAULT_TOL})
    names = known_objects(obs)
    if ck.validate_checks([dict(x) for x in said], names)[1]:
        return None
    if len(clauses) > 1 and conflict(said, obs) is not None:  # clauses that contradict; a lone clause's
        return None  # geometry is validation's to name (tasks.given), as it always was
    return said
