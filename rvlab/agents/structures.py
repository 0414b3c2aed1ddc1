"""New structures past the ladder: composites of the parts the ladder taught, for the curriculum's example.

Why: once every rung is done, a small model asked for "something new" proposes a completed task again (seen
with qwen2.5-coder:1.5b: three asks, three ladder tasks, each refused as completed). The ladder's lever was an
example answer that is a sound next task for this very scene; past the ladder the example is a composite built
from the parts the ladder taught (a tower, a row, cubes in the box, a cube at a spot), laid out on free table
space for this scene, with checks that say exactly where every cube ends. Composites are what a library that
compounds is for: each part is something a learned skill can do, so the planner can call it.

Nothing here names a task of the ladder or of a suite: parts are generic, the choice and the spots come from a
seeded random generator over what this scene holds (cube count, box or not, free space).

Difficulty: each part counts as on the ladder (a cube at a spot 1, a cube in the box 2, two stacked 3, a row of
two 3, a row of three 4, a tower of three 5), plus one for every part beyond the first (doing several things in
one skill, in an order that keeps targets free). Only composites at least as hard as the hardest completed task
are offered, so difficulty never goes back down.

API: `composite_proposal(obs, seed, min_difficulty=0) -> dict | None` (the curriculum's proposal format).
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.agents.ladder import column_text
from rvlab.goals.table import find_layout

Obs = Mapping[str, Any]
ROW_SPACING = 0.08
"""Cubes side by side in a row: 8 cm between centres leaves the fingers room (as the ladder's rows)."""
ATTEMPTS = 40
"""Random compositions tried per call before giving up; each is cheap (a layout search over a grid)."""


@dataclass(frozen=True)
class Part:
    kind: str  # spot | box | tower | row
    size: int  # cubes it uses
    difficulty: int


PARTS = (Part("spot", 1, 1), Part("box", 1, 2), Part("box", 2, 4), Part("tower", 2, 3), Part("tower", 3, 5),
         Part("row", 2, 3), Part("row", 3, 4))


def _cubes(obs: Obs) -> list[str]:
    return [n for n, o in (obs.get("objects") or {}).items() if o.get("shape", "box") == "box"]



def _xy(p: Sequence[float]) -> str:
    return prompts.fmt_vec(p, 3)


def _with_obstacles(obs: Obs, spots: Sequence[Sequence[float]]) -> dict[str, Any]:
    """The observation with a cube-sized obstacle at each spot already promised to an earlier part."""
    objects = dict(obs.get("objects") or {})
    for i, p in enumerate(spots):
        objects[f"__planned_{i}"] = {"position": [p[0], p[1], 0.025], "size": [0.05, 0.05, 0.05], "shape": "box"}
    return {**obs, "objects": objects}


def _part(obs: Obs, part: Part, cubes: list[str], taken: list[list[float]], rng: random.Random,
          ) -> tuple[str, list[dict[str, Any]], list[list[float]]] | None:
    """(description, checks, table spots used) for one part, or None when it does not fit."""
    pref = (rng.uniform(0.4, 0.6), rng.uniform(-0.25, 0.25))
    scene = _with_obstacles(obs, taken)
    if part.kind == "box":
        if not obs.get("box"):
            return None
        names = " and ".join(cubes)
        return (f"put {names} into the box" + (", side by side" if len(cubes) > 1 else ""),
                [{"check": "in_box", "obj": c, "tol": 0.01} for c in cubes], [])
    if part.kind in ("spot", "tower"):
        layout = find_layout(scene, [(0.0, 0.0)], pref=pref)
        if layout is None:
            return None
        xy = layout[0][0]
        if part.kind == "spot":
            return (f"place {cubes[0]} on the table at {_xy(xy)}",
                    [{"check": "near_xy", "obj": cubes[0], "xy": xy, "tol": 0.01},
                     {"check": "on_table", "obj": cubes[0], "tol": 0.01}], [xy])
        return (f"build a tower at {_xy(xy)}: " + column_text(obs, cubes, first=f"{cubes[0]} on the table"),
                [{"check": "near_xy", "obj": cubes[0], "xy": xy, "tol": 0.01},
                 {"check": "stack", "objs": list(cubes), "tol": 0.01}], [xy])
    axis = rng.choice(("x", "y"))
    offsets = [(i * ROW_SPACING, 0.0) for i in range(len(cubes))]
    layout = find_layout(scene, offsets, axes=(axis,), pref=pref)
    if layout is None:
        return None
    pts, axis = layout
    return (f"line up {', '.join(cubes)} along {axis}, {ROW_SPACING} m apart, starting at {_xy(pts[0])}",
            [{"check": "near_xy", "obj": c, "xy": p, "tol": 0.01} for c, p in zip(cubes, pts)]
            + [{"check": "aligned", "objs": list(cubes), "axis": axis, "tol": 0.01}], pts)


def composite_proposal(obs: Obs, seed: int, min_difficulty: int = 0) -> dict[str, Any] | None:
    """A composite of two or three parts over distinct cubes that fits this scene, at least `min_difficulty`
    hard (capped at 10, the top of the scale); None when no composition fits."""
    rng = random.Random(seed)
    cubes = _cubes(obs)
    for _ in range(ATTEMPTS):
        count = rng.choice((2, 2, 3))
        parts = [rng.choice(PARTS) for _ in range(count)]
        if sum(p.size for p in parts) > len(cubes) or sum(p.kind == "box" for p in parts) > 1:
            continue
        difficulty = min(10, sum(p.difficulty for p in parts) + len(parts) - 1)
        if difficulty < min_difficulty:
            continue
        pool = cubes[:]
        rng.shuffle(pool)
        texts, checks, taken, moved = [], [], [], []
        for part in parts:
            chosen, pool = pool[:part.size], pool[part.size:]
            built = _part(obs, part, chosen, taken, rng)
            if built is None:
                break
            text, part_checks, spots = built
            texts.append(text)
            checks += part_checks
            taken += spots
            moved += chosen
        else:
            others = [n for n in (obs.get("objects") or {}) if n not in moved]
            if others:
                checks.append({"check": "unchanged", "except": moved, "tol": 0.01})
            kinds = "_and_".join(dict.fromkeys(p.kind for p in parts))
            description = "; ".join(texts)
            return {"name": f"composite_{kinds}_{seed}", "description": description[0].upper() + description[1:] + ".",
                    "success_criteria": "Every part stands as described; nothing else moves.", "checks": checks,
                    "difficulty": difficulty, "required_skills": ["pick_and_place_cube"]}
    return None
