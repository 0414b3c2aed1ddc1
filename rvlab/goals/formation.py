"""Where a free row goes: objects tied to one another by distances along one axis, and to nothing that stays or
is fixed, are placed as one rigid row, nearest the workspace middle.

Why: searched one object at a time, a row whose members have no anchor starts wherever its first member happens
to stand, and the rest must fit beside it; people expect a row set out where there is room, in the order they
listed it. This is a rule about how free coordinates are placed, stated for every distance along an axis
(`Offset` with an axis) whatever predicate declared it: the members' relative places follow from the
distances, each pair's side from an order on that axis between them (else the list's own order, the row's
natural continuation), the coordinate across the row shared; the row goes where it fits clear of every object
(of where its own members stand too, when it fits so; else over them, and the moves' order sets them aside in
turn), nearest the workspace middle (rvlab.goals.table.find_layout). The spots are the solver's first
candidates only: the goal's checks still judge them, and the search goes on from the ordinary candidates when
they fail.

API: `row_spots(constraints, obs, movable) -> {object: [x, y, z]}` (empty when no member set forms a free row).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from rvlab.goals.constraints import Aligned, Constraint, Offset, Ordered
from rvlab.goals.geometry import AXES
from rvlab.goals.table import FINGER_CLEARANCE, find_layout

__all__ = ["row_spots"]

Obs = Mapping[str, Any]
ANCHORING = (Offset, Ordered, Aligned)
"""The constraints a free row's members may have: relations among them. Any other (a fixed point, a support,
the box, a height, being kept) anchors the member, and the search places it from there instead."""


def _components(offsets: Sequence[Offset]) -> list[list[str]]:
    """The groups of objects the offsets connect, each in first-mention order."""
    groups: list[list[str]] = []
    for c in offsets:
        hit = [g for g in groups if c.a in g or c.b in g]
        merged = [o for g in hit for o in g]
        for o in (c.a, c.b):
            if o not in merged:
                merged.append(o)
        groups = [g for g in groups if g not in hit] + [merged]
    return groups


def _side(a: str, b: str, axis: str, orders: Sequence[Ordered]) -> float | None:
    """+1 when `b` goes past `a` along the axis, -1 before it; the offset's own direction (a then b) when no
    order on that axis relates them; None when orders disagree."""
    sides = {1.0 if (o.a, o.b) == (a, b) else -1.0 for o in orders if o.axis == axis and {o.a, o.b} == {a, b}}
    return 1.0 if not sides else (sides.pop() if len(sides) == 1 else None)


def _offsets(group: list[str], links: Sequence[Offset], orders: Sequence[Ordered]) -> dict[str, float] | None:
    """Each member's place along the axis relative to the first; None when the distances contradict."""
    along: dict[str, float] = {group[0]: 0.0}
    changed = True
    while changed:
        changed = False
        for c in links:
            side = _side(c.a, c.b, c.axis or "", orders)
            if side is None:
                return None
            for p, q, s in ((c.a, c.b, side), (c.b, c.a, -side)):
                if p in along and q not in along:
                    along[q] = along[p] + s * c.d
                    changed = True
                elif p in along and q in along and abs(along[q] - along[p] - s * c.d) > 1e-6:
                    return None
    return along if len(along) == len(group) else None


def row_spots(constraints: Sequence[Constraint], obs: Obs, movable: Sequence[str]) -> dict[str, list[float]]:
    """The free rows' spots (see the module's doc), every member's table centre; {} when there is none."""
    objects = obs["objects"]
    free = set(movable)
    for c in constraints:
        if not isinstance(c, ANCHORING):
            free -= set(c.objects())
    changed = True
    while changed:  # related to something anchored or that stays: placed from it, not as a free row
        changed = False
        for c in constraints:
            if isinstance(c, ANCHORING) and any(o not in free for o in c.objects()) and free & set(c.objects()):
                free -= set(c.objects())
                changed = True
    offsets = [c for c in constraints if isinstance(c, Offset) and c.axis in ("x", "y")]
    orders = [c for c in constraints if isinstance(c, Ordered)]
    out: dict[str, list[float]] = {}
    for group in _components(offsets):
        links = [c for c in offsets if c.a in group]
        axes = {c.axis for c in links}
        if not set(group) <= free or len(axes) != 1:
            continue
        axis = str(axes.pop())
        along = _offsets(group, links, orders)
        half = max(max(float(v) for v in objects[o]["size"][:2]) / 2 for o in group)
        if along is None or any(c.d < 2 * half + FINGER_CLEARANCE[AXES[axis]] for c in links):
            continue  # contradictory, or too tight for the open fingers between members: the search decides
        points = [(along[o], 0.0) for o in group]
        placed = find_layout(obs, points, axes=(axis,), half=half) or \
            find_layout(obs, points, axes=(axis,), half=half, exclude=group)
        if placed:
            for o, xy in zip(group, placed[0]):
                out[o] = [xy[0], xy[1], float(objects[o]["size"][2]) / 2]
    return out
