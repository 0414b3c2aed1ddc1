"""The reference task ladder: nine registered tasks, each a proposal template computed from the scene.

The reference evaluation's nine tasks, easiest first (pick and place to a free spot, cube in box, stack two,
line of three, pyramid of three, row sorted by colour, L-shape, 2x2 square, staircase), each built with real
object names, free target positions and machine-checkable checks. The curriculum shows the next rung as its
example answer (`loop.curriculum_example = "next_rung"`, a lever for small models), and the scripted
stand-in answers with it (and plans each rung with a plan registered against the task's object,
`rvlab.agents.llm.scripted`).

Each task is one `LadderTask`, registered by `@ladder_task(difficulty, skills)` on its builder, in the
manner of ManiSkill's registered tasks: the builder's name is the task's name (written nowhere else), its
docstring says which cubes it takes, where the targets go and when it succeeds, and `TASKS` holds them in
ladder order (the order of registration below). What "randomisation" there is comes from the scene: the
cubes are the scene's free cubes in scene order (`_cubes`), and every target is the free table space nearest
the workspace centre (`rvlab.goals.table.find_layout`), so a seeded layout moves the targets and a fixed
one always gives the same task. Every rung's checks end with `unchanged` for the scene's other objects (when
there are any).
"""

from __future__ import annotations

import inspect
from collections import Counter
from dataclasses import dataclass

from typing import Any, Callable, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.agents.ladder_fixtures import FIXTURE_RUNGS, too_wide
from rvlab.agents.proposal import proposal_data
from rvlab.goals.table import BOX_WALL, find_layout, has_something_on_top, object_height

Obs = Mapping[str, Any]

SPACING = {"x": 0.08, "y": 0.1}
"""Neighbouring cube centres in formations, by direction: the open fingers straddle a cube along world y
(see layout.FINGER_CLEARANCE), so neighbours along y need 5 cm between faces, along x 3 cm do."""
GRID = 0.1  # squares and L-shapes: equal arms, so the y spacing
PYRAMID_SPACING = 0.065  # base cubes of a pyramid (along x): close enough that the top cube rests on both
COLOUR_ORDER = ["red", "orange", "yellow", "green", "cyan", "blue", "purple", "magenta", "pink", "brown", "white",
                "gray", "grey", "black"]
"""Colour order for the sorting task (rainbow, then neutrals); the same list is written into the skill."""


def _cubes(obs: Obs) -> list[str]:
    """Cubes free to move: box-shaped, narrow enough to grasp, resting on the table, nothing on top, not in the
    box."""
    objects = obs.get("objects") or {}
    box = obs.get("box")
    out = []
    for name, o in objects.items():
        if o.get("shape", "box") != "box" or too_wide(o):
            continue
        x, y, z = o["position"]
        h = o["size"][2]
        if abs(z - h / 2) > 0.01:
            continue
        if box and abs(x - box["position"][0]) < box["size"][0] / 2 + BOX_WALL and \
                abs(y - box["position"][1]) < box["size"][1] / 2 + BOX_WALL:
            continue
        if not has_something_on_top(obs, name):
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



def column_text(obs: Obs, column: Sequence[str], first: str | None = None) -> str:
    """`cube_green, then cube_blue on it with its centre at z 0.075`: small models do not work out the height
    of a cube that goes on top (seen with a 1.5B model: it set every cube on the table), so the task says it.
    `first` words the bottom object (default: its name)."""
    parts, z = [column[0] if first is None else first], object_height(obs, column[0])
    for name in column[1:]:
        parts.append(f"then {name} on it with its centre at z {z + object_height(obs, name) / 2:.3f}")
        z += object_height(obs, name)
    return ", ".join(parts)


# ------------------------------------------------------------------------------------------- registry

Proposal = dict[str, Any]
Template = tuple[str, str, list[dict[str, Any]]] | tuple[str, str, list[dict[str, Any]], dict[str, list[str]]]
"""What a builder returns for a scene: the task's description, its success criteria and its checks, and for a
fixture rung that needs one, its start (`rvlab.sim.start_state`: what the arm sets up before the attempts)."""
Builder = Callable[[Obs, list[str]], "Template | None"]

PLACE_SKILLS = ("pick_and_place_cube",)
LINE_SKILLS = ("pick_and_place_cube", "arrange_cubes_in_line")
STACK_SKILLS = ("pick_and_place_cube", "stack_cubes")


@dataclass(frozen=True)
class LadderTask:
    """One rung of the ladder: its stable name (completed/failed lists and recorded runs refer to it), its
    difficulty (1-10), the skills it builds on, and the builder that lays it out for a scene; the builder's
    docstring (`doc`) says which cubes it takes, where the targets go and when it succeeds."""

    name: str
    difficulty: int
    required_skills: tuple[str, ...]
    builder: Builder

    @property
    def doc(self) -> str:
        return inspect.cleandoc(self.builder.__doc__ or "")

    def build(self, obs: Obs, cubes: list[str] | None = None, name: str | None = None) -> Proposal | None:
        """This task for this scene as a proposal (`proposal_data`'s JSON form), None when the scene cannot host
        it. `cubes`: the scene's free cubes (computed when None); `name`: the proposal's (the task's)."""
        template = self.builder(obs, _cubes(obs) if cubes is None else cubes)
        if template is None:
            return None
        description, criteria, checks = template[:3]
        data = proposal_data(self.name if name is None else name, description, criteria, checks, self.difficulty,
                             self.required_skills)
        if len(template) > 3 and template[3]:  # a fixture rung's declared start (rvlab.sim.start_state)
            data["start"] = template[3]
        return data


TASKS: list[LadderTask] = []
"""The reference ladder, easiest first (the order of registration)."""


FIXTURE_TASKS: list[LadderTask] = []
"""The ladder's second part, for a scene with fixtures (rvlab.agents.ladder_fixtures), easiest first."""


def ladder_task(difficulty: int, skills: Sequence[str] = PLACE_SKILLS,
                part: list[LadderTask] = TASKS) -> Callable[[Builder], LadderTask]:
    """Register the decorated builder as the next rung of `part` (the first part by default), named after the
    function."""
    def register(builder: Builder) -> LadderTask:
        task = LadderTask(builder.__name__, difficulty, tuple(skills), builder)
        if any(t.name == task.name for t in TASKS + FIXTURE_TASKS):
            raise ValueError(f"ladder task {task.name!r} is registered twice")
        part.append(task)
        return task
    return register


def task_named(name: str) -> LadderTask | None:
    """The ladder task of that name, in either part (None: not a ladder task)."""
    return next((t for t in TASKS + FIXTURE_TASKS if t.name == name), None)


# ------------------------------------------------------------------------------------------- the rungs

@ladder_task(difficulty=1)
def place_cube_at_spot(obs: Obs, cubes: list[str]) -> Template | None:
    """Pick up a cube and place it on the table at a free spot.

    Cubes: the first free cube. Target: the free spot nearest the workspace centre.
    Success: near_xy(cube, target, 1 cm) and on_table(cube); nothing else moves.
    """
    if not cubes:
        return None
    layout = find_layout(obs, [(0.0, 0.0)])
    if layout is None:
        return None
    c, xy = cubes[0], layout[0][0]
    return (f"Pick up {c} and place it on the table at {_xy(xy)}.",
            f"{c} rests on the table within 1 cm of {_xy(xy)}; nothing else moves.",
            [{"check": "near_xy", "obj": c, "xy": xy, "tol": 0.01}, {"check": "on_table", "obj": c, "tol": 0.01}]
            + _others_unchanged(obs, [c]))


@ladder_task(difficulty=2)
def put_cube_in_box(obs: Obs, cubes: list[str]) -> Template | None:
    """Put a cube into the box (only in a scene with a box).

    Cubes: the first free cube. Target: the box.
    Success: in_box(cube, 1 cm); nothing else moves.
    """
    if not cubes or not obs.get("box"):
        return None
    c = cubes[0]
    return (f"Put {c} into the box.", f"{c} lies inside the box; nothing else moves.",
            [{"check": "in_box", "obj": c, "tol": 0.01}] + _others_unchanged(obs, [c]))


@ladder_task(difficulty=3)
def stack_two_cubes(obs: Obs, cubes: list[str]) -> Template | None:
    """Stack one cube on another where the lower one stands.

    Cubes: the first free cube goes on top of the second.
    Success: on_top(top, bottom, 1 cm); nothing else moves (the bottom cube stays where it is).
    """
    if len(cubes) < 2:
        return None
    top, bottom = cubes[0], cubes[1]
    return (f"Stack {top} on top of {bottom}.", f"{top} rests centred on {bottom}; nothing else moves.",
            [{"check": "on_top", "a": top, "b": bottom, "tol": 0.01}] + _others_unchanged(obs, [top]))


@ladder_task(difficulty=4)
def line_of_three_cubes(obs: Obs, cubes: list[str]) -> Template | None:
    """Arrange three cubes in a straight line.

    Cubes: the first three free cubes. Targets: a row along x (8 cm apart) or y (10 cm apart), whichever fits
    nearer the workspace centre.
    Success: near_xy for each (1 cm), aligned along the axis and spaced as given; nothing else moves.
    """
    if len(cubes) < 3:
        return None
    layout = find_layout(obs, lambda axis: [(i * SPACING[axis], 0.0) for i in range(3)])
    if layout is None:
        return None
    pts, axis = layout
    line = cubes[:3]
    return (
        f"Arrange {', '.join(line)} in a straight line along {axis}, {SPACING[axis]} m apart, starting at "
        f"{_xy(pts[0])}.",
        f"The three cubes stand in a row along {axis} at the given spots; nothing else moves.",
        [{"check": "near_xy", "obj": c, "xy": p, "tol": 0.01} for c, p in zip(line, pts)]
        + [{"check": "aligned", "objs": line, "axis": axis, "tol": 0.01},
           {"check": "spacing", "objs": line, "d": SPACING[axis], "tol": 0.01, "axis": axis}]
        + _others_unchanged(obs, line))


@ladder_task(difficulty=5, skills=LINE_SKILLS)
def pyramid_of_three_cubes(obs: Obs, cubes: list[str]) -> Template | None:
    """Build a pyramid: two base cubes side by side, a third resting across both.

    Cubes: the first two free cubes are the base, the third the top. Targets: base spots 6.5 cm apart along x
    at the free space nearest the workspace centre; the top centred between them.
    Success: near_xy and on_table for each base cube, on_top(top, both bases) and near_xy(top, centre), all
    1 cm; nothing else moves.
    """
    if len(cubes) < 3:
        return None
    layout = find_layout(obs, [(0.0, 0.0), (PYRAMID_SPACING, 0.0)], axes=("x",))
    if layout is None:
        return None
    (p0, p1), _ = layout
    b0, b1, top = cubes[0], cubes[1], cubes[2]
    centre = [round((p0[0] + p1[0]) / 2, 4), round((p0[1] + p1[1]) / 2, 4)]
    top_z = object_height(obs, b0) + object_height(obs, top) / 2
    return (
        f"Build a pyramid: {b0} at {_xy(p0)} and {b1} at {_xy(p1)} side by side, then {top} on top across both, "
        f"its centre at {_xy([*centre, top_z])}.",
        f"{b0} and {b1} rest on the table at their spots; {top} rests on both, centred at {_xy(centre)}.",
        [{"check": "near_xy", "obj": b0, "xy": p0, "tol": 0.01}, {"check": "near_xy", "obj": b1, "xy": p1, "tol": 0.01},
         {"check": "on_table", "obj": b0, "tol": 0.01}, {"check": "on_table", "obj": b1, "tol": 0.01},
         {"check": "on_top", "a": top, "b": [b0, b1], "tol": 0.01},
         {"check": "near_xy", "obj": top, "xy": centre, "tol": 0.01}] + _others_unchanged(obs, [b0, b1, top]))


@ladder_task(difficulty=6, skills=LINE_SKILLS)
def sort_cubes_by_colour(obs: Obs, cubes: list[str]) -> Template | None:
    """Sort cubes by colour (`COLOUR_ORDER`) into an evenly spaced row.

    Cubes: the free cubes that have a colour, at least three of at least two colours; as many as a row fits
    (all, else one fewer, ... down to three). Targets: a row along x or y as for the line, in colour order.
    Success: near_xy for each (1 cm) and order along the axis (1 cm gaps); nothing else moves.
    """
    objects = obs.get("objects") or {}
    coloured = [c for c in cubes if objects[c].get("color")]
    if len(coloured) < 3 or len({objects[c]["color"] for c in coloured}) < 2:
        return None
    for n in range(len(coloured), 2, -1):
        chosen = _colour_sorted(obs, coloured[:n])
        layout = find_layout(obs, lambda axis: [(i * SPACING[axis], 0.0) for i in range(n)])
        if layout is not None:
            pts, axis = layout
            spacing = SPACING[axis]
            colours = ", ".join(objects[c]["color"] for c in chosen)
            return (
                f"Sort {', '.join(chosen)} by colour ({colours}) into a row along {axis}, {spacing} m apart, "
                f"starting at {_xy(pts[0])}.",
                f"The cubes stand in a row along {axis} in colour order ({colours}).",
                [{"check": "near_xy", "obj": c, "xy": p, "tol": 0.01} for c, p in zip(chosen, pts)]
                + [{"check": "order", "objs": chosen, "axis": axis, "min_gap": 0.01}] + _others_unchanged(obs, chosen))
    return None


def _shape(obs: Obs, cubes: list[str], units: list[tuple[int, int]], label: str) -> Template | None:
    """A formation on a grid (units of the x and y spacing): a square grid first, else the tighter x spacing."""
    if len(cubes) < len(units):
        return None
    for sx, sy in ((GRID, GRID), (SPACING["x"], SPACING["y"])):
        layout = find_layout(obs, [(u * sx, v * sy) for u, v in units], axes=("x",))
        if layout is not None:
            break
    else:
        return None
    pts, _ = layout
    chosen = cubes[:len(units)]
    where = "; ".join(f"{c} at {_xy(p)}" for c, p in zip(chosen, pts))
    return (f"Build {label} on the table: {where}.", f"Each cube rests on the table at its spot ({label}).",
            [{"check": "near_xy", "obj": c, "xy": p, "tol": 0.01} for c, p in zip(chosen, pts)]
            + [{"check": "on_table", "obj": c, "tol": 0.01} for c in chosen] + _others_unchanged(obs, chosen))


@ladder_task(difficulty=6, skills=LINE_SKILLS)
def l_shape_of_three_cubes(obs: Obs, cubes: list[str]) -> Template | None:
    """Build an L-shape: a corner cube, one along +x and one along +y.

    Cubes: the first three free cubes (corner, x arm, y arm). Targets: a 10 cm grid, else 8 cm along x and
    10 cm along y, at the free space nearest the workspace centre.
    Success: near_xy (1 cm) and on_table for each; nothing else moves.
    """
    return _shape(obs, cubes, [(0, 0), (1, 0), (0, 1)], "an L-shape")


@ladder_task(difficulty=7, skills=LINE_SKILLS)
def square_of_four_cubes(obs: Obs, cubes: list[str]) -> Template | None:
    """Build a 2x2 square, rows along x.

    Cubes: the first four free cubes (row by row). Targets: as for the L-shape.
    Success: near_xy (1 cm) and on_table for each; nothing else moves.
    """
    return _shape(obs, cubes, [(0, 0), (1, 0), (0, 1), (1, 1)], "a 2x2 square")


@ladder_task(difficulty=8, skills=STACK_SKILLS)
def staircase_of_cubes(obs: Obs, cubes: list[str]) -> Template | None:
    """Build a staircase: columns of height 1, 2, 3 (1, 2 with fewer than six cubes) in a row along x.

    Cubes: the first three (or six) free cubes, column by column, bottom first. Targets: the columns' bases
    8 cm apart along x (the hand would hit a taller neighbouring column along y) at the free space nearest
    the workspace centre.
    Success: near_xy(base, 1 cm) for each column, on_table for the single cube, stack for each taller column;
    nothing else moves.
    """
    heights = [1, 2, 3] if len(cubes) >= 6 else [1, 2]
    if len(cubes) < sum(heights):
        return None
    # Columns along x: the hand is about 20 cm wide along y and would hit a taller neighbouring column.
    layout = find_layout(obs, [(i * SPACING["x"], 0.0) for i in range(len(heights))], axes=("x",))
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
    desc = "; ".join(f"column of {len(c)} ({column_text(obs, c)}) at {_xy(p)}" for c, p in zip(columns, pts))
    return (f"Build a staircase along {axis}: {desc}.",
            f"Columns of height {', '.join(map(str, heights))} stand {SPACING[axis]} m apart along {axis}.",
            checks + _others_unchanged(obs, moved))


# ----------------------------------------------------------------------------- the part for scenes with fixtures

for _difficulty, _skills, _builder in FIXTURE_RUNGS:
    ladder_task(_difficulty, _skills, FIXTURE_TASKS)(_builder)
FIXTURE_PART: tuple[str, ...] = tuple(t.name for t in FIXTURE_TASKS)
"""The second part's rungs by name: on a scene whose observation has fixtures they are the ladder (the first
part's targets are found without the fixtures' footprints), on any other scene they are never offered, so its
ladder is the first part (`TASKS`, `LADDER`) as before."""


def _part(obs: Obs) -> list[LadderTask]:
    """The rungs this scene's ladder offers, in order."""
    return FIXTURE_TASKS if obs.get("articulated") else TASKS


# ------------------------------------------------------------------------------------------ curriculum

LADDER: list[tuple[str, Callable[[Obs, list[str], str], Proposal | None]]] = [(t.name, t.build) for t in TASKS]
"""The reference ladder, easiest first, as (name, build(obs, cubes, name)) pairs (`TASKS` is the registry).
Task names are stable so completed/failed lists can be read back."""
RETRIES_PER_RUNG = 2
"""How often a failed rung is offered again (after every untried one), before the ladder counts it as done:
past the ladder the curriculum builds on what the library holds instead of repeating rungs."""


def next_rung(obs: Obs, completed: set[str] | Sequence[str] = (), failed: Sequence[str] = (),
              rejected: set[str] | Sequence[str] = ()) -> dict[str, Any] | None:
    """The easiest ladder task of this scene's part (`_part`) not completed (failed ones after untried ones, each
    failed one offered again until it failed `RETRIES_PER_RUNG` times) that this scene can host; None when the
    ladder is done."""
    completed, rejected = set(completed), set(rejected)
    failures = Counter(failed)
    cubes = _cubes(obs)
    part = _part(obs)
    for allow_failed in (False, True):
        for task in part:
            key = task.name
            tried = failures[key]
            if key in completed or key in rejected or (tried > 0) != allow_failed or tried >= RETRIES_PER_RUNG:
                continue
            proposal = task.build(obs, cubes, key)
            if proposal is not None:
                return proposal
    return None
