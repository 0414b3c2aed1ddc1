"""The observation's `articulated` table of a scene's fixtures with every joint closed, from the spec alone.

Why: the solver and the goal generator judge goals on observations built without physics
(rvlab.goals.observe); a goal that puts an object into a drawer needs the drawer's inside (where it is, how big)
and its handle (which way it pulls out), which a world's `FixtureSet.observation()` reports from pybullet. A
reset world has every joint at its closed limit, so the same figures follow from the spec's geometry: the
drawer's frame sits on its front face, `size[0] / 2` in front of the cabinet's centre (rvlab.sim.fixture_build,
`drawer_urdf`), the lid's on the hinge atop the back wall. Same shape as `FixtureSet.observation()`;
`tests/test_goals_fixture_table.py` holds the two to each other on a real world.
"""

from __future__ import annotations

import math
from typing import Any

from rvlab.sim.fixtures import LID_LIP, WALL, DrawerSpec, LidBoxSpec

__all__ = ["fixture_table"]


def _world(spec: DrawerSpec | LidBoxSpec, local: tuple[float, float]) -> tuple[float, float]:
    c, s = math.cos(spec.yaw), math.sin(spec.yaw)
    return spec.position[0] + c * local[0] - s * local[1], spec.position[1] + s * local[0] + c * local[1]


def _drawer(d: DrawerSpec) -> dict[str, Any]:
    q = d.limits[0]
    front = -d.size[0] / 2 - q  # the drawer's frame (its front face) along the cabinet's x, pulled out by q
    ix, iy, depth = d.inner_size
    hx, hy, hz = d.handle_position
    centre = _world(d, (front + WALL + ix / 2, 0.0))
    handle = _world(d, (front + hx, hy))
    return {"kind": "drawer", "joint": d.name, "joint_position": round(q, 6), "limits": list(d.limits),
            "open_fraction": 0.0, "handle": [round(v, 6) for v in (*handle, d.size[2] / 2 + hz)],
            "interior": {"center": [round(v, 6) for v in (*centre, d.floor_z)],
                         "size": [round(ix, 6), round(iy, 6), round(depth, 6)], "yaw": d.yaw}}


def _lid_box(b: LidBoxSpec) -> dict[str, Any]:
    ox, _ = b.outer_size
    lid_len = ox + LID_LIP
    hx, hy, hz = b.handle_size
    handle = _world(b, (ox / 2 - (lid_len - b.handle_inset), 0.0))
    return {"kind": "lid_box", "joint": f"{b.name}_lid", "joint_position": round(b.limits[0], 6),
            "limits": list(b.limits), "open_fraction": 0.0,
            "handle": [round(v, 6) for v in (*handle, b.wall_height + WALL + hz / 2)],
            "interior": {"center": [round(v, 6) for v in (*b.position, WALL)],
                         "size": [round(b.inner_size[0], 6), round(b.inner_size[1], 6),
                                  round(b.wall_height - WALL, 6)], "yaw": b.yaw}}


def fixture_table(drawers: tuple[DrawerSpec, ...], lid_boxes: tuple[LidBoxSpec, ...]) -> dict[str, Any]:
    """Name -> the fixture's entry as `FixtureSet.observation()` gives it in a reset world (joints closed)."""
    return {**{d.name: _drawer(d) for d in drawers}, **{b.name: _lid_box(b) for b in lid_boxes}}
