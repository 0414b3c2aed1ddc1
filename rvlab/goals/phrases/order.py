"""Phrase rules for a tower's order and for what stays: two kinds of clause that say no new place but constrain
the rest of a request.

"stack A and B into a tower, A at the bottom", "pile A, B and C into a tower with A at the bottom and C on top",
"build a tower of A and B, bottom first": a tower whose order words pin one order of its objects. "everything
else stays", "move nothing except A", "leave B alone", "keep B and C where they are": the guards a request
says in words (rvlab.goals.phrases.clauses builds one `unchanged` for the whole request from them).

Why here and not as more rows of the request table (rvlab.goals.phrases.requests): an order phrase names objects the
tower already names, so it is read against the tower's list, and a guard is a clause of its own that moves
nothing; each reads whole or not at all, like every rule.

API: `ordered_tower(text, obs, read_tower)`, `kept_clause(text, obs, resolve_objects)`, `tower_order(...)`.
"""

from __future__ import annotations

import itertools
import re
from typing import Any, Callable, Mapping, Sequence

from rvlab.goals.args import DEFAULT_TOL
from rvlab.goals.phrases.clauses import Clause

__all__ = ["kept_clause", "ordered_tower", "tower_order"]

Obs = Mapping[str, Any]
ResolveMany = Callable[..., "list[str] | None"]

_BOTTOM = re.compile(r"^(?P<who>.+?) (?:at|on) the bottom$")
_TOP = re.compile(r"^(?P<who>.+?) (?:on top|at the top|on the top)$")
_WHOLE = {"bottom first": False, "from the bottom up": False, "from the bottom": False,
          "top first": True, "from the top down": True, "from the top": True}
"""An order said of the whole list: False keeps it bottom first, True turns it over (its first object on top)."""
_ORDER_CUT = re.compile(r",\s*(?:with\s+)?|\s+with\s+")


def tower_order(names: Sequence[str], bottom: str | None, top: str | None, reverse: bool = False) -> list[str] | None:
    """The tower's objects bottom first: the list as said (turned over for "top first") when the positions said
    agree with it, else the one order the positions said leave; None when they leave several or none."""
    listed = list(reversed(names)) if reverse else list(names)

    def fits(order: Sequence[str]) -> bool:
        return (bottom is None or order[0] == bottom) and (top is None or order[-1] == top)

    if fits(listed):
        return listed
    orders = [list(o) for o in itertools.permutations(names) if fits(o)]
    return orders[0] if len(orders) == 1 else None


def _positions(words: str, names: Sequence[str], obs: Obs, resolve_one: Callable[[str], str | None]
               ) -> tuple[str | None, str | None, bool] | None:
    """'A at the bottom and B on top', 'bottom first' -> (bottom, top, turned over); None unless every part is
    an order word about one of the tower's own objects, each position said once."""
    bottom = top = None
    reverse = False
    for part in re.split(r"\s*,\s*(?:and\s+)?|\s+and\s+", words):
        if part in _WHOLE:
            reverse = reverse or _WHOLE[part]
            continue
        m_bottom, m_top = _BOTTOM.match(part), _TOP.match(part)
        m = m_bottom or m_top
        who = resolve_one(m["who"]) if m else None
        if who is None or who not in names:
            return None
        if m_bottom:
            if bottom is not None:
                return None
            bottom = who
        else:
            if top is not None:
                return None
            top = who
    return bottom, top, reverse


def ordered_tower(text: str, obs: Obs, read_tower: Callable[[str], Clause | None],
                  resolve_one: Callable[[str], str | None]) -> Clause | None:
    """A tower clause followed by its order words ("..., A at the bottom", "... with A at the bottom and B on
    top", "..., bottom first"), read with the tower bottom first in that order; None unless the places to cut
    the clause that read a tower before them and order words about its own objects after them agree."""
    readings: list[Clause] = []
    for cut in _ORDER_CUT.finditer(text):
        tower = read_tower(text[:cut.start()])
        if tower is None or len(tower.checks) != 1 or tower.checks[0]["check"] != "stack":
            continue
        objs = tower.checks[0]["objs"]
        said = _positions(text[cut.end():], objs, obs, resolve_one)
        order = tower_order(objs, *said) if said is not None and len(objs) <= MAX_TOWER else None
        if order is None:
            continue
        clause = Clause(({**tower.checks[0], "objs": order},), (), tower.keeps_rest, said=tower.said)
        if clause.checks not in [r.checks for r in readings]:
            readings.append(clause)
    return readings[0] if len(readings) == 1 else None


MAX_TOWER = 7
"""The most objects a said order is read for (every order of them is tried)."""


def kept_clause(text: str, obs: Obs, resolve_objects: ResolveMany) -> Clause | None:
    """A clause that says what stays: everything else, everything but some objects, or some objects; None when
    it is not one (or an object phrase in it names no objects)."""
    for form in _REST:
        if form.fullmatch(text):
            return Clause((), rest_except=())
    for form in _REST_BUT:
        m = form.fullmatch(text)
        if m:
            said: list[str] = []
            names = resolve_objects(m["x"], obs, said)
            return Clause((), rest_except=tuple(names), said=tuple(said)) if names else None
    for form in _KEEP:
        m = form.fullmatch(text)
        if m:
            said = []
            names = resolve_objects(m["x"], obs, said)
            return Clause(({"check": "unchanged", "objs": names, "tol": DEFAULT_TOL},), said=tuple(said)) \
                if names else None
    return None


_ELSE = r"(?:everything else|anything else|all else|the rest|all the rest|the others|all the others|every other object)"
_STAY = r"(?:stays?|remains?|is kept|are kept)(?: (?:where it is|where they are|put|in place|as it is|as they are))?"
_REST = (re.compile(rf"{_ELSE} (?:should )?{_STAY}"),
         re.compile(rf"(?:don't|do not|never) (?:move|touch) (?:anything else|the rest|the others)"),
         re.compile(rf"(?:keep|leave) {_ELSE} (?:where it is|where they are|alone|in place|as it is|as they are|put)"))
_REST_BUT = (re.compile(rf"(?:everything|all|every object) (?:but|except|other than) (?P<x>.+?) (?:should )?{_STAY}"),
             re.compile(r"(?:move|touch) nothing (?:but|except|other than) (?P<x>.+)"))
_KEEP = (re.compile(r"(?:don't|do not) (?:move|touch) (?P<x>.+)"),
         re.compile(r"(?:leave|keep) (?P<x>.+?) (?:alone|where it is|where they are|in place|put|as it is|as they are)"),
         re.compile(rf"(?P<x>.+?) (?:should )?(?:stays?|remains?) (?:put|where it is|where they are|in place)"))
