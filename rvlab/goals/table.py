"""Table-layout geometry: free spots and formations on the table, clear of every object and the box.

It lives in the goal model (rvlab.goals) because the solver places free coordinates with it; the agents import
it from here.

The workspace is the scene's (`rvlab.sim.scene.WORKSPACE_X` / `WORKSPACE_Y`, the one definition: scenes are
validated against it, and every target the agents compute or accept must lie in it). Footprints are
axis-aligned rectangles around each object's centre, the box grown by its wall; a target keeps
`FINGER_CLEARANCE` from each. Candidate anchors are a 1 cm grid inside the workspace, nearest a preferred
point first, so every search here is deterministic.

API: `find_layout(obs, offsets, ...) -> (points, axis) | None`, `free_spots(obs, n, ...) -> [[x, y], ...]`,
`free_spot_near(obs, pref, accept, ...) -> [x, y] | None`, `has_something_on_top(obs, name)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from rvlab.goals.geometry import half_extents_xy
from rvlab.sim.scene import WORKSPACE_X, WORKSPACE_Y

__all__ = ["WORKSPACE_X", "WORKSPACE_Y", "TABLE_Z", "FINGER_CLEARANCE", "BOX_WALL", "FIXTURE_MARGIN", "Rect",
           "find_layout", "fixture_footprint", "fixture_footprints", "free_spot_near", "free_spots",
           "has_something_on_top", "object_height", "obstacles"]

Obs = Mapping[str, Any]

TABLE_Z = 0.0
FINGER_CLEARANCE = (0.03, 0.05)
"""Free space (x, y) kept between a target's footprint and any other object's, for the open fingers: they
open to 8 cm across a 5 cm cube along world y when an object is set down at yaw 0 (the seed skill's
default), so a neighbour along y needs more room than one along x (measured: 3 cm along y pushed it)."""
BOX_WALL = 0.01
"""Assumed box wall thickness: the observation gives the inner size only."""


FIXTURE_MARGIN = 0.03
"""Walls, lid and handle around a fixture's inside (m): the observation gives the inside only."""


@dataclass(frozen=True)
class Rect:
    """An axis-aligned footprint: centre and half extents."""
    x: float
    y: float
    hx: float
    hy: float
    label: str = ""

    def overlaps(self, other: "Rect") -> bool:
        return abs(self.x - other.x) < self.hx + other.hx and abs(self.y - other.y) < self.hy + other.hy


def fixture_footprint(name: str, f: Mapping[str, Any], swept: bool = True) -> Rect:
    """A fixture's footprint (an entry of the observation's `articulated` table), axis-aligned: its inside with
    walls around, grown to its handle and, for a drawer, by its whole travel towards the handle (it may be
    pulled out), so nothing is set or pushed where the drawer slides or the hand grasps. `swept=False`: the
    fixture as it stands, for a goal that leaves its joint alone (where the drawer would slide is free then)."""
    inner = f["interior"]
    c, s = abs(math.cos(float(inner["yaw"]))), abs(math.sin(float(inner["yaw"])))
    sx, sy = float(inner["size"][0]), float(inner["size"][1])
    hx, hy = (c * sx + s * sy) / 2 + FIXTURE_MARGIN, (s * sx + c * sy) / 2 + FIXTURE_MARGIN
    cx, cy = float(inner["center"][0]), float(inner["center"][1])
    xs, ys = [cx - hx, cx + hx], [cy - hy, cy + hy]
    handle = [float(v) for v in f["handle"][:2]]
    if f.get("kind") == "drawer" and swept:
        d = math.hypot(handle[0] - cx, handle[1] - cy) or 1.0
        travel = float(f["limits"][1]) - float(f["joint_position"])
        handle = [handle[0] + (handle[0] - cx) / d * travel, handle[1] + (handle[1] - cy) / d * travel]
    xs += [handle[0] - FIXTURE_MARGIN, handle[0] + FIXTURE_MARGIN]
    ys += [handle[1] - FIXTURE_MARGIN, handle[1] + FIXTURE_MARGIN]
    return Rect((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, (max(xs) - min(xs)) / 2,
                (max(ys) - min(ys)) / 2, name)


def fixture_footprints(obs: Obs, still: Iterable[str] = ()) -> list[Rect]:
    """Every fixture's footprint (none in a scene without fixtures, so other scenes' layouts are unchanged);
    those named in `still`, whose joints stay, without the drawer's travel."""
    keep = set(still)
    return [fixture_footprint(name, f, name not in keep) for name, f in (obs.get("articulated") or {}).items()]


def obstacles(obs: Obs, exclude: Iterable[str] = ()) -> list[Rect]:
    """Every footprint a spot keeps clear of: the objects (but `exclude`), the box grown by its wall, the fixtures."""
    skip = set(exclude)
    rects = [Rect(o["position"][0], o["position"][1], *half_extents_xy(o), name)
             for name, o in (obs.get("objects") or {}).items() if name not in skip]
    box = obs.get("box")
    if box:
        rects.append(Rect(box["position"][0], box["position"][1], box["size"][0] / 2 + BOX_WALL,
                          box["size"][1] / 2 + BOX_WALL, "box"))
    return rects + fixture_footprints(obs)


def _clear(x: float, y: float, half: float, rects: Sequence[Rect],
           clearance: tuple[float, float] = FINGER_CLEARANCE) -> bool:
    return all(abs(x - r.x) >= r.hx + half + clearance[0] or abs(y - r.y) >= r.hy + half + clearance[1]
               for r in rects)


@lru_cache(maxsize=64)
def _anchor_arrays(pref: tuple[float, float], margin: float) -> tuple[np.ndarray, np.ndarray]:
    """`_anchors` as two arrays, in the same order (for a vectorised first pass)."""
    grid = _anchors(pref, margin)
    return np.array([p[0] for p in grid]), np.array([p[1] for p in grid])


def _loose_fit(ax: np.ndarray, ay: np.ndarray, pts: Sequence[tuple[float, float]], half: float,
               rects: Sequence[Rect], margin: float) -> np.ndarray:
    """Anchors whose formation points may fit (`pts`: offsets from the anchor), by a test 0.1 mm looser
    than the exact one, so no anchor the exact test takes is dropped; only these are then tested exactly."""
    ok = np.ones(len(ax), dtype=bool)
    slack = 1e-4  # the exact test rounds the points to 0.1 mm first
    for du, dv in pts:
        x, y = ax + du, ay + dv
        ok &= (x >= WORKSPACE_X[0] + margin - slack) & (x <= WORKSPACE_X[1] - margin + slack) & \
            (y >= WORKSPACE_Y[0] + margin - slack) & (y <= WORKSPACE_Y[1] - margin + slack)
        for r in rects:
            ok &= (np.abs(x - r.x) >= r.hx + half + FINGER_CLEARANCE[0] - slack) | \
                (np.abs(y - r.y) >= r.hy + half + FINGER_CLEARANCE[1] - slack)
    return ok


@lru_cache(maxsize=32)  # about 0.4 MB each
def _anchors(pref: tuple[float, float], margin: float) -> tuple[tuple[float, float], ...]:
    """The 1 cm grid inside the workspace less `margin`, nearest `pref` first (ties by x, then y); computed once
    per preferred point (read only)."""
    return tuple(_sorted_anchors(pref, margin))


def _sorted_anchors(pref: tuple[float, float], margin: float) -> list[tuple[float, float]]:
    xs = [round(WORKSPACE_X[0] + margin + 0.01 * i, 3)
          for i in range(int(round((WORKSPACE_X[1] - WORKSPACE_X[0] - 2 * margin) / 0.01)) + 1)]
    ys = [round(WORKSPACE_Y[0] + margin + 0.01 * i, 3)
          for i in range(int(round((WORKSPACE_Y[1] - WORKSPACE_Y[0] - 2 * margin) / 0.01)) + 1)]
    grid = [(x, y) for x in xs for y in ys]
    grid.sort(key=lambda p: (round(math.hypot(p[0] - pref[0], p[1] - pref[1]), 4), p[0], p[1]))
    return grid


def _inside(x: float, y: float, margin: float) -> bool:
    return (WORKSPACE_X[0] + margin - 1e-9 <= x <= WORKSPACE_X[1] - margin + 1e-9
            and WORKSPACE_Y[0] + margin - 1e-9 <= y <= WORKSPACE_Y[1] - margin + 1e-9)


def find_layout(obs: Obs, offsets: Sequence[tuple[float, float]] | Callable[[str], Sequence[tuple[float, float]]], *,
                axes: Sequence[str] = ("x", "y"), half: float = 0.025, pref: tuple[float, float] = (0.5, 0.0),
                margin: float = 0.04, exclude: Iterable[str] = ()) -> tuple[list[list[float]], str] | None:
    """Free table positions for a formation: `offsets` (du, dv) relative to an anchor, u along `axis`
    (or a function of the axis giving them, when spacing differs by direction).

    Every target keeps finger clearance from every object's current footprint (moved ones included, since
    they are still there while the first cubes are placed) and from the box. The formation's centroid is
    kept as close to `pref` (the middle of the workspace) as possible. Deterministic. None if it fits nowhere.
    `exclude`: objects whose current footprint does not count (the caller moves them out of the way first).
    """
    rects = obstacles(obs, exclude)
    best: tuple[float, list[list[float]], str] | None = None
    anchors = _anchors((pref[0], pref[1]), margin)
    gx, gy = _anchor_arrays((pref[0], pref[1]), margin)
    for axis in axes:
        offs = list(offsets(axis) if callable(offsets) else offsets)
        cu = sum(o[0] for o in offs) / len(offs)
        cv = sum(o[1] for o in offs) / len(offs)
        rel = [(du - cu, dv - cv) if axis == "x" else (dv - cv, du - cu) for du, dv in offs]
        maybe = np.flatnonzero(_loose_fit(gx, gy, rel, half, rects, margin))
        for ax, ay in (anchors[i] for i in maybe):  # in anchor order; each tested exactly as before
            if axis == "x":
                pts = [[round(ax + du - cu, 4) + 0.0, round(ay + dv - cv, 4) + 0.0] for du, dv in offs]
            else:
                pts = [[round(ax + dv - cv, 4) + 0.0, round(ay + du - cu, 4) + 0.0] for du, dv in offs]
            if all(_inside(p[0], p[1], margin) and _clear(p[0], p[1], half, rects) for p in pts):
                score = math.hypot(ax - pref[0], ay - pref[1])
                if best is None or score < best[0] - 1e-9:
                    best = (score, pts, axis)
                break
    return (best[1], best[2]) if best else None


def free_spots(obs: Obs, n: int = 4, half: float = 0.025, spread: float = 0.1) -> list[list[float]]:
    """Up to n free table spots for a cube, `spread` apart, nearest the workspace centre first."""
    rects = obstacles(obs)
    spots: list[list[float]] = []
    for x, y in _anchors((0.5, 0.0), 0.04):
        if _clear(x, y, half, rects) and all(math.hypot(x - s[0], y - s[1]) >= spread for s in spots):
            spots.append([x, y])
            if len(spots) == n:
                break
    return spots


def free_spot_near(obs: Obs, pref: tuple[float, float], accept: Callable[[float, float], bool], *,
                   half: float = 0.025, margin: float = 0.04) -> list[float] | None:
    """The free table spot nearest `pref` (on the 1 cm grid, clear of every object and the box) that `accept`
    takes; None when there is none. Deterministic."""
    rects = obstacles(obs)
    for x, y in _anchors(pref, margin):
        if _inside(x, y, margin) and accept(x, y) and _clear(x, y, half, rects):
            return [x, y]
    return None


def has_something_on_top(obs: Obs, name: str) -> bool:
    """Does another object stand over `name` (footprints overlapping, its centre above a quarter of `name`'s
    height over `name`'s centre)? Such an object is not free to move, and nothing more can be set on it."""
    objects = obs.get("objects") or {}
    o = objects[name]
    x, y, z = o["position"]
    hx, hy = half_extents_xy(o)
    return any(other != name and q["position"][2] > z + o["size"][2] / 4
               and abs(q["position"][0] - x) < hx + half_extents_xy(q)[0]
               and abs(q["position"][1] - y) < hy + half_extents_xy(q)[1]
               for other, q in objects.items())


def object_height(obs: Obs, name: str) -> float:
    """An object's height (its size along z): what stacking and resting on the table are computed from."""
    return float((obs.get("objects") or {})[name]["size"][2])
