"""Where each undecided object's centre can still go, given the objects decided so far: the goal's relations
carried through chains of undecided objects.

Why: the candidates for one object (rvlab.goals.candidates) read only its relations to decided partners. A chain
through undecided objects is invisible there: with A decided, B aligned with A and C a fixed distance along x from
B, C's spot is fixed on x already, but C's candidates know nothing of it and are all tried elsewhere; whether
the search finds the goal then hangs on the order the checks were written in. Here the relations are read as
the candidates realize them (an alignment and a distance along an axis as equalities, an order past its gap and
margin, a single support as the same centre) and written as difference constraints per coordinate
(`v - u <= w`, rvlab.goals.relax's `Relaxation`), whose tightest bounds Bellman-Ford gives (`bounds`). A distance along an axis has
two sides: each is its own system, and an object's spans are the feasible systems' bounds (a distance to a
decided object that fits on one side only leaves one span). x and y are independent systems here, so their
sides are chosen apart.

The spans only add candidates (rvlab.goals.search tries them in a pass of their own, once the candidates it
tries first found nothing): relations this model leaves out (a point relative to moving objects, several
supports, heights) are left out, never guessed, so a span is at most wider than the truth.

API: `spans(constraints, place, undecided, wide) -> {obj: {"x": [(lo, hi), ...], "y": [...]}} | None`;
`spans_of(found, obj)`: that object's boxes, each x span with each y span.
"""

from __future__ import annotations

import itertools
import math
from typing import Mapping, Sequence

from rvlab.goals.candidates import MARGIN, ORDER_MARGIN
from rvlab.goals.constraints import Aligned, Constraint, FixedPoint, Inside, Offset, Ordered, RestsOn
from rvlab.goals.geometry import AXES
from rvlab.goals.relax import ORIGIN, Relaxation
from rvlab.goals.state import Placement
from rvlab.goals.table import WORKSPACE_X, WORKSPACE_Y

__all__ = ["Span", "spans", "spans_of"]

Span = tuple[float, float]
MAX_SIDES = 6  # distances whose side is chosen (2**6 systems an axis at most); past them, both sides in one span
EPS = 1e-9


def _fixed_relations(cons: Sequence[Constraint], axis: str, place: Placement, wide: bool
                     ) -> list[tuple[str, str, float, float] | tuple[str, float, float]]:
    """The relations on `axis` that have one reading: (a, b, low, high) between two objects, (obj, low, high)
    on one."""
    out: list = []
    for c in cons:
        if isinstance(c, FixedPoint):
            v = c.x if axis == "x" else c.y
            slack = c.tol / 2 if wide else 0.0  # widened, a written point is its planned tolerance's disc
            out.append((c.obj, v - slack, v + slack))
        elif isinstance(c, RestsOn) and len(c.supports) == 1:
            out.append((c.supports[0], c.obj, 0.0, 0.0))  # set down on the support's centre
        elif isinstance(c, Inside) and place.start.get("box"):
            box, o = place.start["box"], place.start["objects"][c.obj]
            i = AXES[axis]
            inner = box["size"][i] / 2 - o["size"][i] / 2
            out.append((c.obj, box["position"][i] - inner, box["position"][i] + inner))
        elif isinstance(c, Ordered) and c.axis == axis:
            out.append((c.a, c.b, c.gap + ORDER_MARGIN, math.inf))
        elif isinstance(c, Aligned) and "xy"[1 - AXES[c.axis]] == axis:
            out += [(p, q, 0.0, 0.0) for p, q in zip(c.objs, c.objs[1:])]
        elif isinstance(c, Offset) and c.axis is None:
            out.append((c.a, c.b, -c.d, c.d))  # on a circle: within its radius on each axis
    return out


def _axis_spans(cons: Sequence[Constraint], axis: str, place: Placement, undecided: set[str], wide: bool
                ) -> dict[str, list[Span]] | None:
    relations = _fixed_relations(cons, axis, place, wide)
    sided = [c for c in cons if isinstance(c, Offset) and c.axis == axis]
    names = {n for r in relations for n in r if isinstance(n, str)} | {n for c in sided for n in (c.a, c.b)}
    names = {n for n in names if n in undecided or n in place.decided}
    if not names & undecided:
        return {}
    lo, hi = (WORKSPACE_X if axis == "x" else WORKSPACE_Y)
    base = Relaxation()
    for n in names:
        v = (lo + MARGIN, hi - MARGIN) if n in undecided else (place.decided[n][AXES[axis]],) * 2
        base.between(ORIGIN, (n, axis), *v, -1)
    for r in relations:
        if len(r) == 4 and r[0] in names and r[1] in names:
            base.between((r[0], axis), (r[1], axis), r[2], r[3], -1)  # type: ignore[misc]
        elif len(r) == 3 and r[0] in names:
            base.between(ORIGIN, (r[0], axis), r[1], r[2], -1)  # type: ignore[misc]
    sided = [c for c in sided if c.a in names and c.b in names and not (c.a in place.decided and c.b in place.decided)]
    chosen, both = sided[:MAX_SIDES], sided[MAX_SIDES:]
    for c in both:
        base.between((c.a, axis), (c.b, axis), -c.d, c.d, -1)
    found: dict[str, list[Span]] = {}
    for signs in itertools.product((1.0, -1.0), repeat=len(chosen)):
        system = Relaxation(list(base.edges))
        for c, s in zip(chosen, signs):
            system.between((c.a, axis), (c.b, axis), s * c.d, s * c.d, -1)
        bounds = system.bounds()
        if bounds is None:
            continue
        for n in names & undecided:
            span = bounds[(n, axis)]
            if span[0] <= span[1] + EPS and span not in found.setdefault(n, []):
                found[n].append(span)
    return found or None


def spans(cons: Sequence[Constraint], place: Placement, undecided: Sequence[str], wide: bool = False
          ) -> dict[str, dict[str, list[Span]]] | None:
    """Per undecided object the spans its centre may take on x and on y (an axis left out: nothing bounds it
    beyond the table), or None when no side of the distances leaves any: no spot for the undecided objects
    meets the relations as the candidates realize them."""
    out: dict[str, dict[str, list[Span]]] = {}
    todo = set(undecided)
    for axis in "xy":
        found = _axis_spans(cons, axis, place, todo, wide)
        if found is None:
            return None
        for n, s in found.items():
            out.setdefault(n, {})[axis] = s
    return out


def spans_of(found: Mapping[str, Mapping[str, list[Span]]] | None, obj: str) -> list[tuple[Span | None, Span | None]]:
    """`obj`'s boxes: each x span with each y span (None: that axis is free)."""
    if not found or obj not in found:
        return []
    mine = found[obj]
    return list(itertools.product(mine.get("x") or [None], mine.get("y") or [None]))
