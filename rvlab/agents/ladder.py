"""The reference task ladder as proposal templates, computed from the scene.

The reference evaluation's nine tasks, easiest first (pick and place to a free spot, cube in box, stack two,
line of three, pyramid of three, row sorted by colour, L-shape, 2x2 square, staircase), each built with real
object names, free target positions and machine-checkable checks. The curriculum shows the next rung as its
example answer (`loop.curriculum_example = "next_rung"`, a lever for small models), and the scripted
stand-in answers with it.
"""

from __future__ import annotations

from collections import Counter

from typing import Any, Callable, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.agents import curriculum as cur
from rvlab.agents import prompts

Obs = Mapping[str, Any]

SPACING = {"x": 0.08, "y": 0.1}
"""Neighbouring cube centres in formations, by direction: the open fingers straddle a cube along world y
(see curriculum.FINGER_CLEARANCE), so neighbours along y need 5 cm between faces, along x 3 cm do."""
GRID = 0.1  # squares and L-shapes: equal arms, so the y spacing
PYRAMID_SPACING = 0.065  # base cubes of a pyramid (along x): close enough that the top cube rests on both
COLOUR_ORDER = ["red", "orange", "yellow", "green", "cyan", "blue", "purple", "magenta", "pink", "brown", "white",
                "gray", "grey", "black"]
"""Colour order for the sorting task (rainbow, then neutrals); the same list is written into the skill."""


def _cubes(obs: Obs) -> list[str]:
    """Cubes free to move: box-shaped, resting on the table, nothing on top, not in the box."""
    objects = obs.get("objects") or {}
    box = obs.get("box")
    out = []
    for name, o in objects.items():
        if o.get("shape", "box") != "box":
            continue
        x, y, z = o["position"]
        h = o["size"][2]
        if abs(z - h / 2) > 0.01:
            continue
        if box and abs(x - box["position"][0]) < box["size"][0] / 2 + cur.BOX_WALL and \
                abs(y - box["position"][1]) < box["size"][1] / 2 + cur.BOX_WALL:
            continue
        hx, hy = ck.half_extents_xy(o)
        covered = any(other != name and q["position"][2] > z + h / 4
                      and abs(q["position"][0] - x) < hx + ck.half_extents_xy(q)[0]
                      and abs(q["position"][1] - y) < hy + ck.half_extents_xy(q)[1]
                      for other, q in objects.items())
        if not covered:
            out.append(name)
    return out


def _colour_sorted(obs: Obs, names: Sequence[str]) -> list[str]:
    objects = obs.get("objects") or {}
    ordered = [n for c in COLOUR_ORDER for n in names if objects[n].get("color") == c]
    return ordered + [n for n in names if n not in ordered]


def _others_unchanged(obs: Obs, moved: Sequence[str]) -> list[dict[str, Any]]:
    if any(n not in moved for n in (obs.get("objects") or {})):
        return [{"check": "unchanged", "except": list(moved), "tol": 0.01}]
    return []


def _xy(p: Sequence[float]) -> str:
    return prompts.fmt_vec(p, 3)


def _height(obs: Obs, name: str) -> float:
    return float((obs.get("objects") or {})[name]["size"][2])


def _column_text(obs: Obs, column: Sequence[str]) -> str:
    """`cube_green, then cube_blue on it with its centre at z 0.075`: small models do not work out the height
    of a cube that goes on top (seen with a 1.5B model: it set every cube on the table), so the task says it."""
    parts, z = [column[0]], _height(obs, column[0])
    for name in column[1:]:
        parts.append(f"then {name} on it with its centre at z {z + _height(obs, name) / 2:.3f}")
        z += _height(obs, name)
    return ", ".join(parts)


# ------------------------------------------------------------------------------------------ curriculum

Proposal = dict[str, Any]


def _proposal(name: str, description: str, criteria: str, checks: list[dict[str, Any]], difficulty: int,
              skills: Sequence[str] = ("pick_and_place_cube",)) -> Proposal:
    return {"name": name, "description": description, "success_criteria": criteria, "checks": checks,
            "difficulty": difficulty, "required_skills": list(skills)}


def _rung_place(obs: Obs, cubes: list[str], name: str) -> Proposal | None:
    if not cubes:
        return None
    layout = cur.find_layout(obs, [(0.0, 0.0)])
    if layout is None:
        return None
    c, xy = cubes[0], layout[0][0]
    return _proposal(name, f"Pick up {c} and place it on the table at {_xy(xy)}.",
                     f"{c} rests on the table within 1 cm of {_xy(xy)}; nothing else moves.",
                     [{"check": "near_xy", "obj": c, "xy": xy, "tol": 0.01}, {"check": "on_table", "obj": c, "tol": 0.01}]
                     + _others_unchanged(obs, [c]), 1)


def _rung_box(obs: Obs, cubes: list[str], name: str) -> Proposal | None:
    if not cubes or not obs.get("box"):
        return None
    c = cubes[0]
    return _proposal(name, f"Put {c} into the box.", f"{c} lies inside the box; nothing else moves.",
                     [{"check": "in_box", "obj": c, "tol": 0.01}] + _others_unchanged(obs, [c]), 2)


def _rung_stack(obs: Obs, cubes: list[str], name: str) -> Proposal | None:
    if len(cubes) < 2:
        return None
    top, bottom = cubes[0], cubes[1]
    return _proposal(name, f"Stack {top} on top of {bottom}.", f"{top} rests centred on {bottom}; nothing else moves.",
                     [{"check": "on_top", "a": top, "b": bottom, "tol": 0.01}] + _others_unchanged(obs, [top]), 3)


def _rung_line(obs: Obs, cubes: list[str], name: str) -> Proposal | None:
    if len(cubes) < 3:
        return None
    layout = cur.find_layout(obs, lambda axis: [(i * SPACING[axis], 0.0) for i in range(3)])
    if layout is None:
        return None
    pts, axis = layout
    line = cubes[:3]
    return _proposal(
        name, f"Arrange {', '.join(line)} in a straight line along {axis}, {SPACING[axis]} m apart, starting at "
              f"{_xy(pts[0])}.",
        f"The three cubes stand in a row along {axis} at the given spots; nothing else moves.",
        [{"check": "near_xy", "obj": c, "xy": p, "tol": 0.01} for c, p in zip(line, pts)]
        + [{"check": "aligned", "objs": line, "axis": axis, "tol": 0.01},
           {"check": "spacing", "objs": line, "d": SPACING[axis], "tol": 0.01, "axis": axis}]
        + _others_unchanged(obs, line), 4)


def _rung_pyramid(obs: Obs, cubes: list[str], name: str) -> Proposal | None:
    if len(cubes) < 3:
        return None
    layout = cur.find_layout(obs, [(0.0, 0.0), (PYRAMID_SPACING, 0.0)], axes=("x",))
    if layout is None:
        return None
    (p0, p1), _ = layout
    b0, b1, top = cubes[0], cubes[1], cubes[2]
    centre = [round((p0[0] + p1[0]) / 2, 4), round((p0[1] + p1[1]) / 2, 4)]
    top_z = _height(obs, b0) + _height(obs, top) / 2
    return _proposal(
        name, f"Build a pyramid: {b0} at {_xy(p0)} and {b1} at {_xy(p1)} side by side, then {top} on top across both, "
              f"its centre at {_xy([*centre, top_z])}.",
        f"{b0} and {b1} rest on the table at their spots; {top} rests on both, centred at {_xy(centre)}.",
        [{"check": "near_xy", "obj": b0, "xy": p0, "tol": 0.01}, {"check": "near_xy", "obj": b1, "xy": p1, "tol": 0.01},
         {"check": "on_table", "obj": b0, "tol": 0.01}, {"check": "on_table", "obj": b1, "tol": 0.01},
         {"check": "on_top", "a": top, "b": [b0, b1], "tol": 0.01},
         {"check": "near_xy", "obj": top, "xy": centre, "tol": 0.01}] + _others_unchanged(obs, [b0, b1, top]), 5,
        ("pick_and_place_cube", "arrange_cubes_in_line"))


def _rung_sort(obs: Obs, cubes: list[str], name: str) -> Proposal | None:
    objects = obs.get("objects") or {}
    coloured = [c for c in cubes if objects[c].get("color")]
    if len(coloured) < 3 or len({objects[c]["color"] for c in coloured}) < 2:
        return None
    for n in range(len(coloured), 2, -1):
        chosen = _colour_sorted(obs, coloured[:n])
        layout = cur.find_layout(obs, lambda axis: [(i * SPACING[axis], 0.0) for i in range(n)])
        if layout is not None:
            pts, axis = layout
            spacing = SPACING[axis]
            colours = ", ".join(objects[c]["color"] for c in chosen)
            return _proposal(
                name, f"Sort {', '.join(chosen)} by colour ({colours}) into a row along {axis}, {spacing} m apart, "
                      f"starting at {_xy(pts[0])}.",
                f"The cubes stand in a row along {axis} in colour order ({colours}).",
                [{"check": "near_xy", "obj": c, "xy": p, "tol": 0.01} for c, p in zip(chosen, pts)]
                + [{"check": "order", "objs": chosen, "axis": axis, "min_gap": 0.01}] + _others_unchanged(obs, chosen),
                6, ("pick_and_place_cube", "arrange_cubes_in_line"))
    return None


def _rung_shape(obs: Obs, cubes: list[str], name: str, units: list[tuple[int, int]], label: str,
                difficulty: int) -> Proposal | None:
    """A formation on a grid (units of the x and y spacing): a square grid first, else the tighter x spacing."""
    if len(cubes) < len(units):
        return None
    for sx, sy in ((GRID, GRID), (SPACING["x"], SPACING["y"])):
        layout = cur.find_layout(obs, [(u * sx, v * sy) for u, v in units], axes=("x",))
        if layout is not None:
            break
    else:
        return None
    pts, _ = layout
    chosen = cubes[:len(units)]
    where = "; ".join(f"{c} at {_xy(p)}" for c, p in zip(chosen, pts))
    return _proposal(name, f"Build {label} on the table: {where}.", f"Each cube rests on the table at its spot ({label}).",
                     [{"check": "near_xy", "obj": c, "xy": p, "tol": 0.01} for c, p in zip(chosen, pts)]
                     + [{"check": "on_table", "obj": c, "tol": 0.01} for c in chosen] + _others_unchanged(obs, chosen),
                     difficulty, ("pick_and_place_cube", "arrange_cubes_in_line"))


def _rung_staircase(obs: Obs, cubes: list[str], name: str) -> Proposal | None:
    heights = [1, 2, 3] if len(cubes) >= 6 else [1, 2]
    if len(cubes) < sum(heights):
        return None
    # Columns along x: the hand is about 20 cm wide along y and would hit a taller neighbouring column.
    layout = cur.find_layout(obs, [(i * SPACING["x"], 0.0) for i in range(len(heights))], axes=("x",))
    if layout is None:
        return None
    pts, axis = layout
    columns, k = [], 0
    for h in heights:
        columns.append(cubes[k:k + h])
        k += h
    checks: list[dict[str, Any]] = []
    for column, p in zip(columns, pts):
        checks.append({"check": "near_xy", "obj": column[0], "xy": p, "tol": 0.01})
        checks.append({"check": "on_table", "obj": column[0], "tol": 0.01} if len(column) == 1
                      else {"check": "stack", "objs": column, "tol": 0.01})
    moved = [c for column in columns for c in column]
    desc = "; ".join(f"column of {len(c)} ({_column_text(obs, c)}) at {_xy(p)}" for c, p in zip(columns, pts))
    return _proposal(name, f"Build a staircase along {axis}: {desc}.",
                     f"Columns of height {', '.join(map(str, heights))} stand {SPACING[axis]} m apart along {axis}.",
                     checks + _others_unchanged(obs, moved), 8, ("pick_and_place_cube", "stack_cubes"))


LADDER: list[tuple[str, Callable[[Obs, list[str], str], Proposal | None]]] = [
    ("place_cube_at_spot", _rung_place),
    ("put_cube_in_box", _rung_box),
    ("stack_two_cubes", _rung_stack),
    ("line_of_three_cubes", _rung_line),
    ("pyramid_of_three_cubes", _rung_pyramid),
    ("sort_cubes_by_colour", _rung_sort),
    ("l_shape_of_three_cubes", lambda o, c, n: _rung_shape(o, c, n, [(0, 0), (1, 0), (0, 1)], "an L-shape", 6)),
    ("square_of_four_cubes", lambda o, c, n: _rung_shape(o, c, n, [(0, 0), (1, 0), (0, 1), (1, 1)], "a 2x2 square", 7)),
    ("staircase_of_cubes", _rung_staircase),
]
"""The reference ladder, easiest first. Task names are stable so completed/failed lists can be read back."""
RETRIES_PER_RUNG = 2
"""How often a failed rung is offered again (after every untried one), before the ladder counts it as done:
past the ladder the curriculum builds on what the library holds instead of repeating rungs."""


def next_rung(obs: Obs, completed: set[str] | Sequence[str] = (), failed: Sequence[str] = (),
              rejected: set[str] | Sequence[str] = ()) -> dict[str, Any] | None:
    """The easiest ladder task not completed (failed ones after untried ones, each failed one offered again
    until it failed `RETRIES_PER_RUNG` times) that this scene can host; None when the ladder is done."""
    completed, rejected = set(completed), set(rejected)
    failures = Counter(failed)
    cubes = _cubes(obs)
    for allow_failed in (False, True):
        for key, build in LADDER:
            tried = failures[key]
            if key in completed or key in rejected or (tried > 0) != allow_failed or tried >= RETRIES_PER_RUNG:
                continue
            proposal = build(obs, cubes, key)
            if proposal is not None:
                return proposal
    return None
