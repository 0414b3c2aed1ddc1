"""Is a predicted final state physically possible? No two bodies intersect, nothing floats, and nothing that can
only be pushed has left the table.

Why: the goal's checks alone allow states no robot can leave behind (two cubes in one place, a cube resting
on nothing at the height a check asked for), so the solver's predicted state is judged by these too, in its
tests and in `rvlab bench planner` (a predicted state that fails them is a silent failure like a failed check).
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Mapping

from rvlab.goals.geometry import half_extents_xy, pushed_only

__all__ = ["collisions", "lifted_pushed", "overlapping", "unsupported"]

EPS = 1e-4
REST = 0.002  # how far a bottom may be from what carries it


def overlapping(post: Mapping[str, Any], a: str, b: str) -> bool:
    """Do two objects' bodies intersect (footprints and heights both overlapping)?"""
    oa, ob = post["objects"][a], post["objects"][b]
    (ax, ay), (bx, by) = half_extents_xy(oa), half_extents_xy(ob)
    pa, pb = oa["position"], ob["position"]
    return abs(pa[0] - pb[0]) < ax + bx - EPS and abs(pa[1] - pb[1]) < ay + by - EPS and \
        abs(pa[2] - pb[2]) < (oa["size"][2] + ob["size"][2]) / 2 - EPS


def collisions(post: Mapping[str, Any]) -> list[tuple[str, str]]:
    return [(a, b) for a, b in itertools.combinations(post["objects"], 2) if overlapping(post, a, b)]


def _on_floor(o: Mapping[str, Any], bottom: float, inner: Mapping[str, Any]) -> bool:
    """Does `o`'s centre stand over an interior's floor (its own frame, turned by its yaw), its bottom on it?"""
    (cx, cy, floor), (ix, iy, _), yaw = inner["center"], inner["size"], float(inner["yaw"])
    dx, dy = o["position"][0] - cx, o["position"][1] - cy
    c, s = math.cos(yaw), math.sin(yaw)
    return abs(bottom - floor) < REST and abs(c * dx + s * dy) <= ix / 2 and abs(-s * dx + c * dy) <= iy / 2


def unsupported(post: Mapping[str, Any]) -> list[str]:
    """Objects above the table that nothing carries: no other object's top under their bottom (footprints
    overlapping) and not on the box floor nor on a fixture's inside floor (its `articulated` interior)."""
    out = []
    box = post.get("box")
    floors = [f["interior"] for f in (post.get("articulated") or {}).values()]
    for name, o in post["objects"].items():
        bottom = o["position"][2] - o["size"][2] / 2
        if bottom < REST:
            continue
        if box and abs(bottom - box["position"][2]) < REST and \
                abs(o["position"][0] - box["position"][0]) <= box["size"][0] / 2 and \
                abs(o["position"][1] - box["position"][1]) <= box["size"][1] / 2:
            continue
        if any(_on_floor(o, bottom, inner) for inner in floors):
            continue
        hx, hy = half_extents_xy(o)
        carried = any(abs(q["position"][2] + q["size"][2] / 2 - bottom) < REST
                      and abs(q["position"][0] - o["position"][0]) < hx + half_extents_xy(q)[0]
                      and abs(q["position"][1] - o["position"][1]) < hy + half_extents_xy(q)[1]
                      for n, q in post["objects"].items() if n != name)
        if not carried:
            out.append(name)
    return out


def lifted_pushed(post: Mapping[str, Any]) -> list[str]:
    """Objects that can only be pushed (too wide for the open fingers) standing anywhere but on the table: no
    robot leaves such a state behind, whatever carries them."""
    return [n for n, o in post["objects"].items()
            if pushed_only(o) and o["position"][2] - o["size"][2] / 2 > REST]
