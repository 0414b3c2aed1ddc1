"""Candidate centres for one object, given what is decided: the solver's branching.

Why this shape: every relative constraint, once its partner is decided, either fixes a coordinate (aligned:
the partner's across value; an offset along an axis: the partner's value plus or minus the distance), bounds
one (an order: past the partner by the gap), or puts the centre on a circle (an offset in the plane); fixed
points fix both. What stays free is searched on the table's 1 cm grid, nearest the object's own start first
(the fewest and shortest moves), keeping the open fingers' clearance from everything decided and from the box
(rvlab.goals.table's rule). Candidates are spread (no two within `SPREAD`), so backtracking tries different
places rather than the same one shifted by a centimetre. Which candidate is right is never decided here: the
search evaluates the goal's checks on each.
"""

from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass, field, replace
from typing import Collection, Iterator, Mapping, Sequence

import numpy as np

from rvlab.goals.constraints import Aligned, Constraint, FixedPoint, Offset, Ordered
from rvlab.goals.predicates_relational import RelativePoint
from rvlab.goals.skill_part import open_interior
from rvlab.goals.geometry import AXES
from rvlab.goals.state import Placement, footprint
from rvlab.goals.table import BOX_WALL, FINGER_CLEARANCE, WORKSPACE_X, WORKSPACE_Y, fixture_footprints

__all__ = ["BOX_SPOT_GAP", "Level", "MARGIN", "SPREAD", "candidates"]

Level = tuple[str, tuple[str, ...]]  # ("table", ()), ("box", ()), ("on", supports), ("inside", (fixture,))
MARGIN = 0.04  # the workspace's edge kept free (as rvlab.goals.table's anchors)
SPREAD = 0.04
BOX_SPOT_GAP = 0.015  # between neighbours in the box: two 5 cm cubes side by side in 13 cm with room to spare
FIXED_CLEARANCE = (BOX_SPOT_GAP, FINGER_CLEARANCE[1])
"""What a spot fixed by its relations to decided objects keeps from its neighbours: the fingers close along y,
so along x a gap as in the box is enough (formations such as a pyramid's base need it); along y they need their
full room."""
GIVEN_CLEARANCE = (0.0, 0.0)
"""What a spot the checks name outright (a fixed point, or one carried to a support under it) keeps: nothing
beyond not intersecting. The person chose that spot, so the solver takes it as given rather than calling the
goal unreachable (cubes set 5 cm apart, side by side, is a goal people write)."""
ORDER_MARGIN = 0.01  # past an order's gap, so the robot's millimetres do not decide it
DISC_SHARE = 0.9  # of the planned (halved) tolerance a widened spot may lie from its written point
DISC_STEP = 0.0025  # the grid a written point's disc is sampled on
DISC_ROOMS = (FINGER_CLEARANCE, FIXED_CLEARANCE, (DISC_STEP, DISC_STEP), GIVEN_CLEARANCE)
"""The room a spot in a written point's disc keeps from its neighbours, most first: the fingers' room, then
the gap a relation keeps, then a step of the disc's grid (a pushed block sliding past a cube does not rub it),
then only not intersecting."""
SAME = 1e-4

_XS = np.round(np.arange(WORKSPACE_X[0] + MARGIN, WORKSPACE_X[1] - MARGIN + 1e-9, 0.01), 3)
_YS = np.round(np.arange(WORKSPACE_Y[0] + MARGIN, WORKSPACE_Y[1] - MARGIN + 1e-9, 0.01), 3)
_GX, _GY = (a.ravel() for a in np.meshgrid(_XS, _YS, indexing="ij"))


@dataclass
class Rules:
    """What the decided partners say about one object's centre on the table."""
    values: dict[str, list[float] | None] = field(default_factory=lambda: {"x": None, "y": None})
    low: dict[str, float] = field(default_factory=lambda: {"x": WORKSPACE_X[0] + MARGIN, "y": WORKSPACE_Y[0] + MARGIN})
    high: dict[str, float] = field(default_factory=lambda: {"x": WORKSPACE_X[1] - MARGIN, "y": WORKSPACE_Y[1] - MARGIN})
    circles: list[tuple[float, float, float]] = field(default_factory=list)  # (x, y, radius)
    given: set[str] = field(default_factory=set)  # axes a fixed point of the checks fixes (not a relation)
    disc: tuple[float, float, float] | None = None  # widened: (x, y, radius) a written point's tolerance allows

    def fix(self, axis: str, options: Sequence[float]) -> None:
        old = self.values[axis]
        new = list(options) if old is None else [v for v in old if any(abs(v - o) < SAME for o in options)]
        self.values[axis] = new

    def admits(self, x: float, y: float) -> bool:
        """Do the rules allow a centre at (x, y)?"""
        for axis, v in (("x", x), ("y", y)):
            vals = self.values[axis]
            if not self.low[axis] - 1e-9 <= v <= self.high[axis] + 1e-9:
                return False
            if vals is not None and not any(abs(v - o) < SAME for o in vals):
                return False
        return all(abs(math.hypot(x - cx, y - cy) - d) < SAME for cx, cy, d in self.circles)

    def allowed(self, axis: str) -> list[float] | None:
        vals = self.values[axis]
        if vals is None:
            return None
        return [v for v in vals if self.low[axis] - 1e-9 <= v <= self.high[axis] + 1e-9]


Bounds = Mapping[str, Mapping[str, tuple[float, float]]]  # object -> axis -> (low, high)


def order_bounds(cons: Sequence[Constraint], place: Placement, movable: Sequence[str]) -> dict[str, dict[str, tuple[float, float]]]:
    """Each movable object's range on x and y before anything is decided: the reachable table, narrowed by the
    orders it is in, transitively (an object that must be past two others cannot start at the table's edge)."""
    b = {o: {"x": (WORKSPACE_X[0] + MARGIN, WORKSPACE_X[1] - MARGIN),
             "y": (WORKSPACE_Y[0] + MARGIN, WORKSPACE_Y[1] - MARGIN)} for o in movable}
    for o, pos in place.decided.items():
        b[o] = {"x": (pos[0], pos[0]), "y": (pos[1], pos[1])}
    orders = [c for c in cons if isinstance(c, Ordered) and c.axis in ("x", "y") and c.a in b and c.b in b]
    for _ in range(len(b) + 1):
        changed = False
        for c in orders:
            (la, ha), (lb, hb) = b[c.a][c.axis], b[c.b][c.axis]
            step = c.gap + ORDER_MARGIN
            nb, na = (max(lb, la + step), hb), (la, min(ha, hb - step))
            if c.b in movable and nb != (lb, hb):
                b[c.b] = {**b[c.b], c.axis: nb}
                changed = True
            if c.a in movable and na != (la, ha):
                b[c.a] = {**b[c.a], c.axis: na}
                changed = True
        if not changed:
            break
    return b


def relative_xy(c: RelativePoint, at: Mapping[str, Sequence[float]]) -> tuple[float, float]:
    """The point of a relative constraint from its references' centres `at`: the first reference plus the
    weighted differences of the others from it, plus (dx, dy). For weights summing to one this is the affine
    combination; for references kept where they stand it is the predicate's own sum (`a + f * (b - a)`, or the
    reference plus the step from it), so a resolved point is the fixed one it replaces (to a rounding of the
    last bit at most, far below the 0.1 mm the targets are rounded to)."""
    p0 = at[c.refs[0]]
    x, y = float(p0[0]), float(p0[1])
    for ref, w in zip(c.refs[1:], c.weights[1:]):
        x += w * (float(at[ref][0]) - float(p0[0]))
        y += w * (float(at[ref][1]) - float(p0[1]))
    return x + c.dx, y + c.dy


def rules_for(obj: str, cons: Sequence[Constraint], place: Placement, fixed: Mapping[str, Mapping[str, float]],
              bounds: Bounds | None = None, wide: bool = False) -> Rules:
    """The coordinate rules on `obj` from its constraints whose partners are decided, from coordinates its
    equalities carry from elsewhere (`fixed`: a fixed point reached through rests-on and aligned), and from its
    order bounds. `wide`: a point the checks write for `obj` is a disc, its tolerance as the solver plans it
    (half), inside the workspace itself rather than its kept edge (the person named the spot)."""
    r = Rules()
    written = [c for c in cons if isinstance(c, FixedPoint) and c.obj == obj]
    if wide and written:
        c = written[0]
        r.disc = (c.x, c.y, c.tol / 2 * DISC_SHARE)
        r.low, r.high = {"x": WORKSPACE_X[0], "y": WORKSPACE_Y[0]}, {"x": WORKSPACE_X[1], "y": WORKSPACE_Y[1]}
    for axis, (low, high) in (() if r.disc else ((bounds or {}).get(obj) or {}).items()):
        r.low[axis], r.high[axis] = max(r.low[axis], low), min(r.high[axis], high)
    for axis, v in fixed.get(obj, {}).items():
        r.fix(axis, [v])
        r.given.add(axis)
    for c in cons:
        if isinstance(c, FixedPoint) and c.obj == obj:
            r.fix("x", [c.x])
            r.fix("y", [c.y])
            r.given |= {"x", "y"}
        elif isinstance(c, Aligned) and obj in c.objs:
            across = "xy"[1 - AXES[c.axis]]
            partners = [o for o in c.objs if o != obj and o in place.decided]
            if partners:
                r.fix(across, [place.decided[partners[0]][AXES[across]]])
        elif isinstance(c, Offset) and obj in (c.a, c.b):
            other = c.b if obj == c.a else c.a
            if other not in place.decided:
                continue
            p = place.decided[other]
            if c.axis is None:
                r.circles.append((p[0], p[1], c.d))
            else:
                i = AXES[c.axis]
                r.fix(c.axis, [p[i] + c.d, p[i] - c.d])
        elif isinstance(c, Ordered) and c.axis in ("x", "y") and obj in (c.a, c.b):
            other = c.b if obj == c.a else c.a
            if other not in place.decided:
                continue
            v = place.decided[other][AXES[c.axis]]
            if obj == c.b:
                r.low[c.axis] = max(r.low[c.axis], v + c.gap + ORDER_MARGIN)
            else:
                r.high[c.axis] = min(r.high[c.axis], v - c.gap - ORDER_MARGIN)
    return r


def _rects(place: Placement, obj: str, also: Sequence[str], still: Collection[str] | None = None) -> np.ndarray:
    """Footprints (x, y, hx, hy) to keep clear of: every decided object, the named undecided ones at their
    start, the box grown by its wall, and the fixtures (those in `still`, whose joints the goal leaves alone,
    as they stand: no drawer's travel)."""
    rows = []
    for name in list(place.decided) + [a for a in also if a not in place.decided]:
        if name == obj:
            continue
        c = place.centre(name)
        rows.append((c[0], c[1], *place.half(name)))
    box = place.start.get("box")
    if box:
        rows.append((box["position"][0], box["position"][1], box["size"][0] / 2 + BOX_WALL,
                     box["size"][1] / 2 + BOX_WALL))
    rows += [(r.x, r.y, r.hx, r.hy) for r in fixture_footprints(place.start, still or ())]  # a drawer's travel
    return np.array(rows, dtype=float).reshape(-1, 4)


def _clear(xs: np.ndarray, ys: np.ndarray, half: tuple[float, float], rects: np.ndarray,
           clearance: tuple[float, float] = FINGER_CLEARANCE) -> np.ndarray:
    ok = np.ones(len(xs), dtype=bool)
    cx, cy = clearance
    for rx, ry, hx, hy in rects:
        ok &= (np.abs(xs - rx) >= hx + half[0] + cx - 1e-9) | (np.abs(ys - ry) >= hy + half[1] + cy - 1e-9)
    return ok


@lru_cache(maxsize=256)
def _sorted_grid(x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
    """The whole table grid, nearest (x, y) first (ties by x, then y): computed once per preferred point."""
    order = np.argsort(np.round(np.hypot(_GX - x, _GY - y), 4), kind="stable")  # the grid is x-major already
    return _GX[order], _GY[order]


def _points(r: Rules, pref: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Every point the rules allow, nearest `pref` first (grid points where a coordinate is free)."""
    xs, ys = r.allowed("x"), r.allowed("y")
    if r.circles:
        cx, cy, d = r.circles[0]
        pts = []
        if xs is not None or ys is not None:
            for x in xs if xs is not None else []:
                if abs(x - cx) <= d:
                    h = math.sqrt(max(d * d - (x - cx) ** 2, 0.0))
                    pts += [(x, cy + h), (x, cy - h)]
            for y in ys if ys is not None else []:
                if abs(y - cy) <= d:
                    h = math.sqrt(max(d * d - (y - cy) ** 2, 0.0))
                    pts += [(cx + h, y), (cx - h, y)]
        else:
            pts = [(cx + d * math.cos(k * math.pi / 8), cy + d * math.sin(k * math.pi / 8)) for k in range(16)]
        px = np.array([p[0] for p in pts], dtype=float)
        py = np.array([p[1] for p in pts], dtype=float)
        keep = (px >= r.low["x"] - 1e-9) & (px <= r.high["x"] + 1e-9) & (py >= r.low["y"] - 1e-9) & \
            (py <= r.high["y"] + 1e-9)
        px, py = px[keep], py[keep]
    elif xs is not None and ys is not None:
        px = np.array([x for x in xs for _ in ys], dtype=float)
        py = np.array([y for _ in xs for y in ys], dtype=float)
    elif xs is None and ys is None:
        gx, gy = _sorted_grid(round(pref[0], 4), round(pref[1], 4))
        keep = (gx >= r.low["x"] - 1e-9) & (gx <= r.high["x"] + 1e-9) & (gy >= r.low["y"] - 1e-9) & \
            (gy <= r.high["y"] + 1e-9)
        px, py = gx[keep], gy[keep]
        if r.low["x"] <= pref[0] <= r.high["x"] and r.low["y"] <= pref[1] <= r.high["y"]:
            px, py = np.concatenate([[pref[0]], px]), np.concatenate([[pref[1]], py])
        return px, py
    else:
        if xs is not None:
            gx = np.array(xs, dtype=float)
        else:
            gx = _XS[(_XS >= r.low["x"] - 1e-9) & (_XS <= r.high["x"] + 1e-9)]
            if r.low["x"] <= pref[0] <= r.high["x"]:
                gx = np.concatenate([[pref[0]], gx])
        if ys is not None:
            gy = np.array(ys, dtype=float)
        else:
            gy = _YS[(_YS >= r.low["y"] - 1e-9) & (_YS <= r.high["y"] + 1e-9)]
            if r.low["y"] <= pref[1] <= r.high["y"]:
                gy = np.concatenate([[pref[1]], gy])
        px, py = (a.ravel() for a in np.meshgrid(gx, gy, indexing="ij"))
    order = np.lexsort((py, px, np.round(np.hypot(px - pref[0], py - pref[1]), 4)))
    return px[order], py[order]


def _spread(px: np.ndarray, py: np.ndarray, k: int, spread: float = SPREAD) -> Iterator[tuple[float, float]]:
    taken: list[tuple[float, float]] = []
    for start in range(0, len(px), 256):  # in chunks: the first few hundred points nearly always suffice
        for x, y in zip(px[start:start + 256].tolist(), py[start:start + 256].tolist()):
            if all(math.hypot(x - a, y - b) >= spread for a, b in taken):
                taken.append((x, y))
                yield x, y
                if len(taken) == k:
                    return


def _preferred(r: Rules, start: tuple[float, float], ahead: Collection[str] = "xy") -> tuple[float, float]:
    """Where to look first: the start, or, on an axis an order narrows and where an undecided object is still to
    be ordered against this one (`ahead`), the start kept off the narrowed end by a quarter of the room (an
    object placed at the very edge its order allows leaves the next one none). Past an order whose partners are
    all decided, the nearest spot that clears it is the shortest move."""
    out = list(start)
    for i, axis in enumerate("xy"):
        if axis not in ahead:
            continue
        full = (WORKSPACE_X if axis == "x" else WORKSPACE_Y)
        lo, hi = r.low[axis], r.high[axis]
        if lo > full[0] + MARGIN + 1e-9 or hi < full[1] - MARGIN - 1e-9:
            room = (hi - lo) / 4
            out[i] = min(max(out[i], lo + room), hi - room) if hi > lo else out[i]
    return out[0], out[1]


def _disc_points(r: Rules) -> tuple[np.ndarray, np.ndarray]:
    """A written point's disc on a fine grid, the point itself first, then nearest it; inside the rules' bounds
    (the workspace)."""
    assert r.disc is not None
    cx, cy, rad = r.disc
    n = int(rad / DISC_STEP)
    steps = np.arange(-n, n + 1) * DISC_STEP
    gx, gy = (a.ravel() for a in np.meshgrid(cx + steps, cy + steps, indexing="ij"))
    d = np.hypot(gx - cx, gy - cy)
    keep = (d <= rad + 1e-9) & (gx >= r.low["x"] - 1e-9) & (gx <= r.high["x"] + 1e-9) & \
        (gy >= r.low["y"] - 1e-9) & (gy <= r.high["y"] + 1e-9)
    gx, gy, d = gx[keep], gy[keep], d[keep]
    order = np.lexsort((gy, gx, np.round(d, 6)))
    return gx[order], gy[order]


def table_candidates(obj: str, r: Rules, place: Placement, waiting: Sequence[str], k: int,
                     spread: float = SPREAD, ahead: Collection[str] = "xy",
                     still: Collection[str] | None = None) -> list[list[float]]:
    """Up to k centres on the table: first those clear of the waiting movers' start spots too, then the rest.
    A spot the rules fix in both coordinates keeps only the gap the fingers need (`FIXED_CLEARANCE`), none when
    the checks name it outright (`GIVEN_CLEARANCE`); a spot the solver chooses keeps the full clearance."""
    o = place.start["objects"][obj]
    chosen = r.allowed("x") is None or r.allowed("y") is None or bool(r.circles)
    half = (o["size"][0] / 2, o["size"][1] / 2)  # set down square to the axes
    z = o["size"][2] / 2
    start = (float(o["position"][0]), float(o["position"][1]))
    out: list[list[float]] = []
    if r.admits(*start):  # where it stands: clear of what it started beside; it must be clear of what moved since
        near = np.array([(p["position"][0], p["position"][1], *footprint(p))
                         for p in (place.obj(n) for n in place.moved if n != obj)], dtype=float).reshape(-1, 4)
        if _clear(np.array([start[0]]), np.array([start[1]]), footprint(o), near)[0]:
            out.append([start[0], start[1], float(o["position"][2])])
    px, py = _disc_points(r) if r.disc else _points(r, _preferred(r, start, ahead))
    if len(px) == 0:
        return out
    for also in (waiting, ()):
        room = FINGER_CLEARANCE if chosen else GIVEN_CLEARANCE if r.given == {"x", "y"} else FIXED_CLEARANCE
        rects = _rects(place, obj, also, still)
        if r.disc:  # a written point's disc: the spots keeping the most room first, each nearest the point
            tiers = [_clear(px, py, half, rects, t) for t in DISC_ROOMS]
            ok = np.zeros(len(px), dtype=bool)
            rank = np.full(len(px), len(tiers))
            for i, t in reversed(list(enumerate(tiers))):
                rank[t] = i
                ok |= t
            order = np.argsort(rank, kind="stable")
            px, py, ok = px[order], py[order], ok[order]
        else:
            ok = _clear(px, py, half, rects, room)
        for x, y in _spread(px[ok], py[ok], k, DISC_STEP * 2 if r.disc else spread):
            if not any(abs(x - c[0]) < SAME and abs(y - c[1]) < SAME for c in out):
                out.append([round(x, 4) + 0.0, round(y, 4) + 0.0, z])
        if len(out) >= k:
            break
    return out[:k]


def box_slots(place: Placement, obj: str, count: int) -> list[list[float]]:
    """Floor spots in the box for `count` objects: the centre for one, side by side along x for two (the
    fingers close along y), rows of two beyond; the other slots after, for when some are taken."""
    box = place.start["box"]
    bx, by, floor = box["position"]
    o = place.start["objects"][obj]
    width = max(max(place.start["objects"][n]["size"][:2]) for n in place.start["objects"]) + BOX_SPOT_GAP
    grid = [(c - 0.5, r - 0.5) for r in range(2) for c in range(2)]
    pairs = [(-0.5, 0.0), (0.5, 0.0)]
    pattern = [(0.0, 0.0)] + pairs + grid if count <= 1 else pairs + grid if count == 2 else grid + pairs
    spots = [[bx + u * width, by + v * width, floor + o["size"][2] / 2] for u, v in pattern]
    inner = (box["size"][0] / 2 - o["size"][0] / 2, box["size"][1] / 2 - o["size"][1] / 2)
    return [[round(s[0], 4), round(s[1], 4), round(s[2], 4)] for s in spots
            if abs(s[0] - bx) <= inner[0] + 1e-9 and abs(s[1] - by) <= inner[1] + 1e-9]


def open_ended(obj: str, cons: Sequence[Constraint], place: Placement, fixed: Mapping[str, Mapping[str, float]],
               bounds: Bounds) -> bool:
    """Can `obj` (undecided) still get a centre on the table, by its rules alone? A cheap look ahead, so a
    choice that leaves a later object no room is dropped at once rather than after everything in between."""
    r = rules_for(obj, cons, place, fixed, bounds)
    return all(r.low[a] <= r.high[a] + 1e-9 and r.allowed(a) != [] for a in "xy")


def _ahead(obj: str, cons: Sequence[Constraint], place: Placement) -> set[str]:
    """The axes an order still to be met against an undecided object narrows for `obj`."""
    return {c.axis for c in cons if isinstance(c, Ordered) and obj in (c.a, c.b)
            and (c.b if obj == c.a else c.a) not in place.decided}


def candidates(obj: str, level: Level, cons: Sequence[Constraint], place: Placement,
               fixed: Mapping[str, Mapping[str, float]], waiting: Sequence[str], box_count: int,
               bounds: Bounds | None = None, k: int = 4, spread: float = SPREAD,
               still: Collection[str] | None = None) -> list[list[float]]:
    """Centres for `obj` at `level` to try, best first; [] when the level cannot be reached now. `still`: the
    search is widened (rvlab.goals.search): a point the checks write is its tolerance's disc, and the fixtures
    named are those whose joints the goal leaves alone."""
    kind, supports = level
    o = place.start["objects"][obj]
    if kind == "on":
        if any(s not in place.decided for s in supports):
            return []
        xs = [place.decided[s][0] for s in supports]
        ys = [place.decided[s][1] for s in supports]
        z = max(place.top(s) for s in supports) + o["size"][2] / 2
        return [[round(sum(xs) / len(xs), 4), round(sum(ys) / len(ys), 4), round(z, 4)]]
    if kind == "inside":  # a fixture's interior as it is when open (rvlab.goals.skill_part), at a spot fixed there
        spot = open_interior(place.start, supports[0])
        r = rules_for(obj, cons, place, fixed, bounds)
        xs, ys = r.values["x"], r.values["y"]
        if spot is None or xs is None or ys is None:
            return []
        z = spot[0][2] + o["size"][2] / 2
        return [[round(x, 4) + 0.0, round(y, 4) + 0.0, round(z, 4) + 0.0] for x in xs for y in ys]
    if kind == "box":
        if not place.start.get("box"):
            return []
        r = rules_for(obj, cons, place, fixed)
        xs, ys = r.values["x"], r.values["y"]
        slots = box_slots(place, obj, box_count)
        if xs is not None and ys is not None:  # a spot the checks fix, when it is inside the box
            box, o = place.start["box"], place.start["objects"][obj]
            inner = (box["size"][0] / 2 - o["size"][0] / 2, box["size"][1] / 2 - o["size"][1] / 2)
            slots = [[x, y, slots[0][2]] for x in xs for y in ys
                     if abs(x - box["position"][0]) <= inner[0] + 1e-9 and abs(y - box["position"][1]) <= inner[1] + 1e-9
                     ] if slots else []
        return [s for s in slots if (xs is None or any(abs(s[0] - v) < SAME for v in xs))
                and (ys is None or any(abs(s[1] - v) < SAME for v in ys))]
    ahead = _ahead(obj, cons, place)
    wide = still is not None
    return table_candidates(obj, rules_for(obj, cons, place, fixed, bounds, wide), place, waiting, k, spread, ahead,
                            still)


def span_candidates(obj: str, cons: Sequence[Constraint], place: Placement, fixed: Mapping[str, Mapping[str, float]],
                    waiting: Sequence[str], boxes: Sequence[tuple[tuple[float, float] | None, tuple[float, float] | None]],
                    bounds: Bounds | None = None, k: int = 4, spread: float = SPREAD,
                    still: Collection[str] | None = None) -> list[list[float]]:
    """Table centres for `obj` inside each of `boxes` (a span on x and on y, None for a free axis: where the
    goal's relations carried through undecided objects let it go, rvlab.goals.propagate), up to k a box, by
    the same rules and clearances as `candidates`. A span of no width fixes that coordinate."""
    wide = still is not None
    base = rules_for(obj, cons, place, fixed, bounds, wide)
    ahead = _ahead(obj, cons, place)
    out: list[list[float]] = []
    for box in boxes:
        r = replace(base, values=dict(base.values), low=dict(base.low), high=dict(base.high),
                    circles=list(base.circles), given=set(base.given))
        for axis, span in zip("xy", box):
            if span is None:
                continue
            lo, hi = span
            r.low[axis], r.high[axis] = max(r.low[axis], lo - 1e-6), min(r.high[axis], hi + 1e-6)
            if hi - lo < 1e-6:
                r.fix(axis, [round((lo + hi) / 2, 6)])
        if any(r.low[a] > r.high[a] or r.allowed(a) == [] for a in "xy"):
            continue
        for spot in table_candidates(obj, r, place, waiting, k, spread, ahead, still):
            if not any(all(abs(a - b) < SAME for a, b in zip(spot, q)) for q in out):
                out.append(spot)
    return out


def co_support_spots(obj: str, partners: Sequence[str], place: Placement) -> list[list[float]]:
    """Spots beside a decided co-support (two objects that carry one across them): one footprint and the
    fingers' clearance away along x or y, so what rests across them overlaps both."""
    out = []
    o = place.start["objects"][obj]
    for p in partners:
        if p not in place.decided:
            continue
        q = place.obj(p)
        for axis in (0, 1):
            step = (o["size"][axis] + footprint(q)[axis] * 2) / 2 + FINGER_CLEARANCE[axis]
            for sign in (1.0, -1.0):
                c = list(place.decided[p])
                c[axis] += sign * step
                c[2] = o["size"][2] / 2
                out.append([round(c[0], 4), round(c[1], 4), c[2]])
    return out
