"""Is a goal impossible? A sound relaxation of its constraints as difference constraints, per coordinate.

Why a relaxation: the solver's search looks at a finite set of candidate spots, so its failing proves nothing.
Here every constraint is widened to bounds on single coordinates and on differences of two objects'
coordinates (`v - u <= w`), which Bellman-Ford decides exactly: a negative cycle is a set of constraints no
placement can meet, and the checks it came from are the conflict. Widening only ever keeps solutions (a tol
becomes an interval, an overlap a bound on the offset, a distance in the plane a bound on each axis), so
"infeasible" here is a proof; "feasible" is not a promise, the search has to find the spots. A distance along
an axis with no known side, and two objects forced onto the same row at the same level (which must not
overlap), are disjunctions: each side is tried, and the goal is impossible when every choice has a cycle.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from rvlab.goals.constraints import (Aligned, AtHeight, Constraint, FixedPoint, Inside, Kept, Offset, OnTable,
                                     Ordered, Raised, RestsOn)
from rvlab.goals.geometry import AXES, half_extents_xy
from rvlab.sim.scene import WORKSPACE_X, WORKSPACE_Y

__all__ = ["ORIGIN", "Relaxation", "conflicts"]

ORIGIN = ("", "")
Node = tuple[str, str]  # (object, axis)
EPS = 1e-9


@dataclass
class Relaxation:
    """Edges `value(v) - value(u) <= w`, each with the checks it came from (-1: the scene itself)."""
    edges: list[tuple[Node, Node, float, frozenset[int]]] = field(default_factory=list)

    def upper(self, n: Node, w: float, src: int) -> None:
        self.edges.append((ORIGIN, n, w, frozenset({src})))

    def lower(self, n: Node, w: float, src: int) -> None:
        self.edges.append((n, ORIGIN, -w, frozenset({src})))

    def between(self, a: Node, b: Node, low: float, high: float, src: int | frozenset[int]) -> None:
        """low <= value(b) - value(a) <= high (`src`: one check, or every check the bound rests on)."""
        srcs = src if isinstance(src, frozenset) else frozenset({src})
        self.edges.append((a, b, high, srcs))
        self.edges.append((b, a, -low, srcs))

    def bounds(self) -> dict[Node, tuple[float, float]] | None:
        """Each node's tightest (low, high) from the origin's edges (shortest paths to it and from it), or None
        when the system has no solution. Why here: the search's spans (rvlab.goals.propagate) are the same
        difference constraints, read for where an object can still go rather than for a proof."""
        nodes = {ORIGIN} | {u for u, _, _, _ in self.edges} | {v for _, v, _, _ in self.edges}
        upper = _shortest(((u, v, w) for u, v, w, _ in self.edges), nodes)
        lower = None if upper is None else _shortest(((v, u, w) for u, v, w, _ in self.edges), nodes)
        if upper is None or lower is None:
            return None
        return {n: (-lower[n], upper[n]) for n in nodes if n != ORIGIN}

    def negative_cycle(self) -> frozenset[int] | None:
        """The checks on one negative cycle, or None when the system is feasible."""
        nodes = {ORIGIN} | {u for u, _, _, _ in self.edges} | {v for _, v, _, _ in self.edges}
        dist = {n: 0.0 for n in nodes}
        pred: dict[Node, tuple[Node, frozenset[int]]] = {}
        last = None
        for _ in range(len(nodes)):
            last = None
            for u, v, w, src in self.edges:
                if dist[u] + w < dist[v] - EPS:
                    dist[v], pred[v], last = dist[u] + w, (u, src), v
            if last is None:
                return None
        node = last
        for _ in range(len(nodes)):
            node = pred[node][0]
        cycle, cur = set(), node
        while True:
            u, src = pred[cur]
            cycle |= src
            cur = u
            if cur == node:
                break
        return frozenset(s for s in cycle if s >= 0)


def _shortest(edges: Iterable[tuple[Node, Node, float]], nodes: set[Node]) -> dict[Node, float] | None:
    """Bellman-Ford from the origin over `edges` (u, v, w); None when a negative cycle is reachable."""
    edges = list(edges)
    dist = {n: math.inf for n in nodes}
    dist[ORIGIN] = 0.0
    for _ in range(len(nodes)):
        changed = False
        for u, v, w in edges:
            if dist[u] + w < dist[v] - EPS:
                dist[v], changed = dist[u] + w, True
        if not changed:
            return dist
    return None


def _max_half(o: Mapping[str, Any]) -> float:
    """The largest half extent a footprint can have at any yaw (a moved object may end turned)."""
    return math.hypot(o["size"][0], o["size"][1]) / 2 if o.get("shape") != "cylinder" else o["size"][0] / 2


def _still(cons: Sequence[Constraint], obj: str) -> int:
    """The check that keeps a still object where it is (`unchanged`), or -1 when nothing asks it to move."""
    return next((c.source for c in cons if isinstance(c, Kept) and obj in c.objs), -1)


def _level(cons: Sequence[Constraint], obj: str, obs: Mapping[str, Any], movable: set[str]
           ) -> tuple[float, float, int] | None:
    """(centre height, slack, the check forcing it) that `obj` is forced to by a constraint on it alone, or its
    height when it does not move."""
    if obj not in movable:
        return float(obs["objects"][obj]["position"][2]), 0.0, _still(cons, obj)
    for c in cons:
        if isinstance(c, OnTable) and c.obj == obj:
            return obs["objects"][obj]["size"][2] / 2, c.tol, c.source
        if isinstance(c, (AtHeight, FixedPoint)) and getattr(c, "obj") == obj and getattr(c, "z", None) is not None:
            return float(c.z), c.tol, c.source  # type: ignore[arg-type]
    return None


def _same_level(cons: Sequence[Constraint], obs: Mapping[str, Any], movable: set[str], a: str, b: str
                ) -> frozenset[int] | None:
    """The checks that force `a` and `b` to heights at which their bodies overlap in z (so they cannot share a
    spot; empty when neither moves), or None when nothing does. Why the checks: a conflict that rests on
    these heights must name them, or a person drops the wrong check."""
    la, lb = _level(cons, a, obs, movable), _level(cons, b, obs, movable)
    if la is None or lb is None:
        return None
    objects = obs["objects"]
    if abs(la[0] - lb[0]) + la[1] + lb[1] >= (objects[a]["size"][2] + objects[b]["size"][2]) / 2 - 1e-6:
        return None
    return frozenset(s for s in (la[2], lb[2]) if s >= 0)


def build(cons: Sequence[Constraint], obs: Mapping[str, Any], movable: set[str],
          signs: Mapping[tuple[str, str, str], float], start: Mapping[str, Any] | None = None) -> Relaxation:
    """The edges for one choice of sides (`signs`). `obs`: where the objects that do not move stand; `start`
    (default `obs`): the scene before anything moved, which a lift and a kept spot are measured from."""
    objects = obs["objects"]
    before = (start or obs)["objects"]
    r = Relaxation()
    involved = {o for c in cons for o in c.objects() if o in objects}
    keeps = {o: c.source for c in cons if isinstance(c, Kept) for o in c.objs}  # still because a check says so
    for o in involved:
        pos = objects[o]["position"]
        if o not in movable:
            for axis in "xyz":
                r.upper((o, axis), pos[AXES[axis]], keeps.get(o, -1))
                r.lower((o, axis), pos[AXES[axis]], keeps.get(o, -1))
            continue
        r.lower((o, "x"), WORKSPACE_X[0], -1)
        r.upper((o, "x"), WORKSPACE_X[1], -1)
        r.lower((o, "y"), WORKSPACE_Y[0], -1)
        r.upper((o, "y"), WORKSPACE_Y[1], -1)
        r.lower((o, "z"), objects[o]["size"][2] / 2 - 0.01, -1)
    box = obs.get("box")
    for c in cons:
        s = c.source
        if isinstance(c, FixedPoint):
            for axis, v in (("x", c.x), ("y", c.y), ("z", c.z)):
                if v is not None:
                    r.upper((c.obj, axis), v + c.tol, s)
                    r.lower((c.obj, axis), v - c.tol, s)
        elif isinstance(c, Kept):
            for o in c.objs:
                if o in movable:
                    for axis in "xyz":
                        v = before[o]["position"][AXES[axis]]
                        r.upper((o, axis), v + c.tol, s)
                        r.lower((o, axis), v - c.tol, s)
        elif isinstance(c, RestsOn):
            for b in c.supports:
                reach = _max_half(objects[c.obj]) + (_max_half(objects[b]) if b in movable else
                                                     max(half_extents_xy(objects[b])))
                for axis in "xy":
                    r.between((c.obj, axis), (b, axis), -reach, reach, s)
                gap = (objects[c.obj]["size"][2] + objects[b]["size"][2]) / 2
                r.between((b, "z"), (c.obj, "z"), gap - c.tol, gap + c.tol, s)
        elif isinstance(c, Inside):
            if box is None:
                r.upper((c.obj, "z"), -1.0, s)  # no container: nothing can be in it
                r.lower((c.obj, "z"), 1.0, s)
                continue
            (bx, by, floor), (ix, iy, wall) = box["position"], box["size"]
            for axis, centre, half in (("x", bx, ix / 2), ("y", by, iy / 2)):
                r.upper((c.obj, axis), centre + half, s)
                r.lower((c.obj, axis), centre - half, s)
            r.upper((c.obj, "z"), floor + wall, s)
            r.lower((c.obj, "z"), floor - c.tol, s)
        elif isinstance(c, OnTable):
            h = objects[c.obj]["size"][2] / 2
            r.upper((c.obj, "z"), h + c.tol, s)
            r.lower((c.obj, "z"), h - c.tol, s)
        elif isinstance(c, AtHeight):
            r.upper((c.obj, "z"), c.z + c.tol, s)
            r.lower((c.obj, "z"), c.z - c.tol, s)
        elif isinstance(c, Raised):
            r.lower((c.obj, "z"), before[c.obj]["position"][2] + c.dz, s)
        elif isinstance(c, Ordered):
            r.between((c.a, c.axis), (c.b, c.axis), c.gap, math.inf, s)
        elif isinstance(c, Aligned):
            across = "xy"[1 - AXES[c.axis]]
            for p, q in zip(c.objs, c.objs[1:]):
                r.between((p, across), (q, across), -2 * c.tol, 2 * c.tol, s)
        elif isinstance(c, Offset):
            if c.axis is None:
                for axis in "xy":
                    r.between((c.a, axis), (c.b, axis), -(c.d + c.tol), c.d + c.tol, s)
            else:
                sign = signs.get((c.a, c.b, c.axis))
                low, high = c.d - c.tol, c.d + c.tol
                bounds = (-high, high) if sign is None else (low, high) if sign > 0 else (-high, -low)
                r.between((c.a, c.axis), (c.b, c.axis), *bounds, s)
    return r


def _same_row_pairs(cons: Sequence[Constraint], obs: Mapping[str, Any], movable: set[str]
                    ) -> list[tuple[str, str, str, float, frozenset[int]]]:
    """Pairs that are forced onto one row (aligned) at one level, so they must be apart along the row:
    (a, b, axis, the least distance of their centres, the aligned check and those forcing the level)."""
    objects = obs["objects"]
    out = []
    for c in cons:
        if not isinstance(c, Aligned):
            continue
        u = AXES[c.axis]
        for a, b in itertools.combinations(c.objs, 2):
            level = _same_level(cons, obs, movable, a, b)
            if level is None:
                continue
            (ua, va), (ub, vb) = _least_halves(objects[a], a in movable), _least_halves(objects[b], b in movable)
            if 2 * c.tol >= va[1 - u] + vb[1 - u]:
                continue  # the row's tolerance lets them pass beside each other
            out.append((a, b, c.axis, ua[u] + ub[u], level | {c.source}))
    return out


def _least_halves(o: Mapping[str, Any], movable: bool) -> tuple[tuple[float, float], tuple[float, float]]:
    """(half extents along x, y it has at least) twice: a moved object at its narrowest yaw, a still one as it
    stands (the pair keeps the call sites readable: first for along the row, second for across it)."""
    if movable:
        least = min(o["size"][:2]) / 2
        return (least, least), (least, least)
    h = half_extents_xy(o)
    return h, h


def _pinned(cons: Sequence[Constraint], obs: Mapping[str, Any], movable: set[str], obj: str
            ) -> tuple[float, float, float, int] | None:
    """(x, y, slack, check) when `obj`'s centre is held in place: a fixed point, kept, or not moving (-1)."""
    if obj not in movable:
        p = obs["objects"][obj]["position"]
        return float(p[0]), float(p[1]), 0.0, _still(cons, obj)
    for c in cons:
        if isinstance(c, FixedPoint) and c.obj == obj:
            return c.x, c.y, c.tol, c.source
    return None


def _forced_overlaps(cons: Sequence[Constraint], obs: Mapping[str, Any], movable: set[str]) -> frozenset[int] | None:
    """Two objects held at spots so close, at one level, that their footprints must overlap."""
    objects = obs["objects"]
    names = sorted({o for c in cons for o in c.objects() if o in objects})
    for i, a in enumerate(names):
        pa = _pinned(cons, obs, movable, a)
        if pa is None:
            continue
        for b in names[i + 1:]:
            pb = _pinned(cons, obs, movable, b)
            if pb is None or (a not in movable and b not in movable):
                continue
            level = _same_level(cons, obs, movable, a, b)
            if level is None:
                continue
            (ha, _), (hb, _) = _least_halves(objects[a], a in movable), _least_halves(objects[b], b in movable)
            slack = pa[2] + pb[2]
            if abs(pa[0] - pb[0]) + slack < ha[0] + hb[0] and abs(pa[1] - pb[1]) + slack < ha[1] + hb[1]:
                return level | frozenset(s for s in (pa[3], pb[3]) if s >= 0)
    return None


def conflicts(cons: Sequence[Constraint], obs: Mapping[str, Any], movable: set[str],
              start: Mapping[str, Any] | None = None) -> frozenset[int] | None:
    """The checks that cannot hold together, or None when the relaxation has a solution. `obs` with `start`:
    a partial placement (the objects decided stand where `obs` has them, the others are `movable`) over the
    scene as it started, so the search can ask whether what it decided still leaves a way."""
    overlap = _forced_overlaps(cons, obs, movable)
    if overlap:
        return overlap
    offsets = [(c.a, c.b, c.axis) for c in cons if isinstance(c, Offset) and c.axis is not None]
    apart = _same_row_pairs(cons, obs, movable)
    keys = list(dict.fromkeys([(a, b, ax) for a, b, ax in offsets] +
                              [(a, b, ax) for a, b, ax, _, _ in apart
                               if (a, b, ax) not in offsets and (b, a, ax) not in offsets]))
    if len(keys) > 10:
        keys = keys[:10]  # beyond 2**10 choices the rest stay one-sided bounds (still a sound relaxation)
    found: set[int] = set()
    for choice in itertools.product((1.0, -1.0), repeat=len(keys)):
        signs = dict(zip(keys, choice))
        r = build(cons, obs, movable, signs, start)
        for a, b, axis, least, src in apart:
            sign = signs.get((a, b, axis))
            if sign is None:
                sign = -signs[(b, a, axis)] if (b, a, axis) in signs else None
            if sign is None:
                continue
            low = least if sign > 0 else -math.inf
            high = math.inf if sign > 0 else -least
            r.between((a, axis), (b, axis), low, high, src)
        cycle = r.negative_cycle()
        if cycle is None:
            return None
        found |= cycle
    return frozenset(found)
