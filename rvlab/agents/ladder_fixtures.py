"""The ladder's second part, for a scene with fixtures: drawers, lidded boxes, blocks to push, cubes to turn.

Why a part of its own: none of these tasks is a pick-and-place, so the skills the ladder's first part teaches
cannot do them and the solver leaves them to the skill (rvlab.goals.predicates_articulated). A small model
needs a path: the primitives first (open a drawer, close it, open a lid, close it, push a block, turn a cube),
then composites that call them (a cube shut in the drawer, a cube shut in the lidded box, a cube set against a
pushed block). `rvlab.agents.ladder` registers the builders below, in this order, after its own rungs, and
offers only these on a scene whose observation has fixtures.

Every builder reads the observation only: the fixtures' names, kinds and joint limits from its `articulated`
table, the objects' sizes and positions; no coordinate is fixed. A builder returns None when the scene cannot
host the task now. A close rung on a closed fixture declares a start (`rvlab.sim.start_state`: the arm opens
the fixture before the first attempt, and every attempt is reset to that), because with the default
`loop.scene_reset = per_attempt` every task starts from the scene file, where everything is closed, and a
close task would otherwise never be offered.

What a rung says is what a small model needs to write the primitive from the robot API alone: which handle,
which way its joint moves (the handle pose's `pull_direction`, a lid's `hinge`) and how far, every figure
computed from the observation (a fixture's travel from its limits, a push's direction from its target).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Iterator, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.goals.geometry import half_extents_xy, pushed_only
from rvlab.goals.predicates_articulated import CLOSED_FRACTION, IsOpen
from rvlab.goals.table import Rect, obstacles
from rvlab.sim.reference_motions import PUSH_WIDTH
from rvlab.sim.scene import WORKSPACE_X, WORKSPACE_Y

Obs = Mapping[str, Any]
Template = tuple[str, str, list[dict[str, Any]]] | tuple[str, str, list[dict[str, Any]], dict[str, list[str]]]
"""(description, success criteria, checks[, start]): a start only where the task needs one
(`rvlab.sim.start_state`)."""

OPEN_FRACTION = 0.8
"""How far a drawer counts as opened by the open rung: most of its travel, room for a cube behind the front."""
UPRIGHT_MARGIN = math.radians(15)
"""How far short of upright the open rung asks a lid: near upright its weight hardly pulls it shut (the hinge's
friction holds it), it hangs over the opening by a quarter of its length at most (sin 15 deg), and its handle is
still in front of the hinge, in reach to close it again. A lid let go settles back a few degrees (the motion
bench's lid, let go at 80 deg, rests at 78), so the margin leaves room for that."""
PUSH_DISTANCES = (0.1, 0.07, 0.05)
"""How far the push rungs move a block, the longest that fits first: far enough that a nudge does not do it,
short enough to stay on a table with fixtures."""
PUSH_TOL = 0.02  # a pushed block slides; 2 cm is what a careful push reaches (rvlab bench motion)
TURN = math.pi / 2
AGAINST_GAP = 0.005  # a cube set against a block: 5 mm between their faces
FINGER_ROOM = 0.02  # half the closed fingers' footprint, kept free behind a block before a push
FINGERS_ACROSS = PUSH_WIDTH / 2 + 0.025  # half the pushing fingers' span across the push: the opening, a finger, room
HAND_HALF = 0.11
"""Half the hand's width along its fingers' axis (the Panda hand's bounding box is 21 cm across), with room: a
push with the fingers across it sweeps this wide above the fingers. Seen on the workshop: a push whose fingers
had room struck the lidded box with the hand, 250 N, and the block never moved."""
HAND_DEPTH = 0.04  # half the hand's depth across its fingers' axis, with room
HAND_UNDERSIDE = 0.06  # m above the table: the hand's underside while the fingers push at a low object's middle
PUSH_DIRECTIONS = ((-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 0.0))
"""Tried in this order: towards the robot first (the hand pushes from behind the block), then sideways."""


def fixtures_of(obs: Obs, kind: str) -> list[str]:
    """The scene's fixtures of one kind (`drawer`, `lid_box`), in scene order."""
    return [n for n, f in (obs.get("articulated") or {}).items() if f.get("kind") == kind]


def too_wide(o: Mapping[str, Any]) -> bool:
    """A box the open fingers cannot straddle either way: it can only be pushed (the goal model's one rule,
    rvlab.goals.geometry.pushed_only, which the solver keeps on the table)."""
    return pushed_only(o)


def pushables(obs: Obs) -> list[str]:
    return [n for n, o in (obs.get("objects") or {}).items() if too_wide(o)]


def _unchanged(obs: Obs, moved: Sequence[str]) -> list[dict[str, Any]]:
    """Nothing but `moved` moves (every object named when nothing is: `unchanged` needs one list or the other)."""
    objects = obs.get("objects") or {}
    if not moved:
        return [{"check": "unchanged", "objs": list(objects), "tol": 0.01}] if objects else []
    if any(n not in moved for n in objects):
        return [{"check": "unchanged", "except": list(moved), "tol": 0.01}]
    return []


def open_fraction_for(fixture: Mapping[str, Any]) -> float:
    """The open rung's fraction: a drawer most of its travel (OPEN_FRACTION); a lid UPRIGHT_MARGIN short of
    upright when its travel goes that far, else most of its travel."""
    lo, hi = (float(v) for v in fixture["limits"])
    if fixture.get("kind") == "lid_box" and hi - lo > math.pi / 2 - UPRIGHT_MARGIN:
        return round(min(OPEN_FRACTION, (math.pi / 2 - UPRIGHT_MARGIN - lo) / (hi - lo)), 2)
    return OPEN_FRACTION


def _is_open(obs: Obs, name: str) -> bool:
    return float(obs["articulated"][name]["open_fraction"]) > CLOSED_FRACTION


# -------------------------------------------------------------------------------------- free table for a push

def push_target(obs: Obs, name: str, room: float = 0.0) -> tuple[list[float], tuple[float, float]] | None:
    """Where a push takes the object, and the direction: the first of `push_targets`, or None."""
    return next(push_targets(obs, name, room), None)


def push_targets(obs: Obs, name: str, room: float = 0.0) -> Iterator[tuple[list[float], tuple[float, float]]]:
    """Every push that fits, the longest of PUSH_DISTANCES first and, for each, PUSH_DIRECTIONS in order: its
    swept path (and the hand's room behind the object, and `room` beyond it) stays in the workspace and clear of
    every other object and fixture."""
    o = obs["objects"][name]
    x, y = float(o["position"][0]), float(o["position"][1])
    hx, hy = half_extents_xy(o)
    rects = obstacles(obs, [name])  # the objects, the box, the fixtures with their travel
    tall = _tall(obs, name)
    for dist, (dx, dy) in ((d, v) for d in PUSH_DISTANCES for v in PUSH_DIRECTIONS):
        tx, ty = x + dx * dist, y + dy * dist
        ex, ey = tx + dx * room, ty + dy * room
        swept = Rect((x + ex) / 2, (y + ey) / 2, abs(ex - x) / 2 + hx + 0.01, abs(ey - y) / 2 + hy + 0.01)
        reach = FINGER_ROOM + (hx if dx else hy)  # the fingers' room behind the block at the start
        fingers = Rect(x - dx * reach, y - dy * reach, FINGER_ROOM if dx else FINGERS_ACROSS,
                       FINGERS_ACROSS if dx else FINGER_ROOM)
        if _in_workspace(Rect(tx, ty, hx, hy)) and \
                not any(swept.overlaps(r) or fingers.overlaps(r) for r in rects) and \
                not any(_hand_sweep(x, y, (dx, dy), reach, dist).overlaps(r) for r in tall):
            yield [round(tx, 4), round(ty, 4)], (dx, dy)


def _in_workspace(r: Rect) -> bool:
    return WORKSPACE_X[0] <= r.x - r.hx and r.x + r.hx <= WORKSPACE_X[1] and \
        WORKSPACE_Y[0] <= r.y - r.hy and r.y + r.hy <= WORKSPACE_Y[1]


def against_spot(obs: Obs, block: str, xy: Sequence[float], side: str, cube: str) -> Rect | None:
    """The footprint `cube` takes set against `block`'s face on `side` once the block rests at `xy`
    (AGAINST_GAP between the faces), with the fingers' room around it; None when that is off the workspace or on
    another object or fixture (the block's and the cube's own start places are free by then)."""
    (ux, uy), = [d for d, s in SIDE_OF.items() if s == side]
    bx, by = half_extents_xy(obs["objects"][block])
    cx, cy = half_extents_xy(obs["objects"][cube])
    reach = (bx + cx if ux else by + cy) + AGAINST_GAP
    spot = Rect(float(xy[0]) + ux * reach, float(xy[1]) + uy * reach, cx + FINGER_ROOM, cy + FINGER_ROOM)
    clear = not any(spot.overlaps(r) for r in obstacles(obs, [block, cube]))
    return spot if clear and _in_workspace(Rect(spot.x, spot.y, cx, cy)) else None


def _tall(obs: Obs, exclude: str) -> list[Rect]:
    """What the hand itself would strike on a push: the fixtures, the box, and objects taller than the hand's
    underside at the push's height (the hand is wider than the fingers, and only they go lower)."""
    objects = obs.get("objects") or {}
    short = {n for n, o in objects.items() if float(o["position"][2]) + float(o["size"][2]) / 2 < HAND_UNDERSIDE}
    return obstacles(obs, short | {exclude})


def _hand_sweep(x: float, y: float, d: tuple[float, float], reach: float, dist: float) -> Rect:
    """The hand's footprint from behind the object to the push's end: HAND_HALF across the push (the fingers'
    axis lies across it), HAND_DEPTH along it."""
    start = (x - d[0] * reach, y - d[1] * reach)
    end = (start[0] + d[0] * (dist + FINGER_ROOM), start[1] + d[1] * (dist + FINGER_ROOM))
    along = abs(end[0] - start[0]) / 2 + HAND_DEPTH if d[0] else HAND_HALF
    across = abs(end[1] - start[1]) / 2 + HAND_DEPTH if d[1] else HAND_HALF
    return Rect((start[0] + end[0]) / 2, (start[1] + end[1]) / 2, along, across)


SIDE_OF = {(-1.0, 0.0): "towards_robot", (1.0, 0.0): "away_from_robot", (0.0, 1.0): "left", (0.0, -1.0): "right"}
WAY_WORDS = {"towards_robot": "towards the robot, -x", "away_from_robot": "away from the robot, +x",
             "left": "to the left, +y", "right": "to the right, -y"}
AGAINST_SIDES = {d: (SIDE_OF[d], *(SIDE_OF[p] for p in ((d[1], d[0]), (-d[1], -d[0]))),
                     SIDE_OF[(-d[0], -d[1])]) for d in SIDE_OF}
"""For a push in a direction, the faces a cube is set against, in order: the face the push led with (the cube a
stop ahead of it), the two faces across the push, the face the hand pushed (where the hand stood is free)."""
FACE_WORDS = {"towards_robot": "the face towards the robot", "away_from_robot": "the face away from the robot",
              "left": "its left face (+y)", "right": "its right face (-y)"}


def _push_words(obs: Obs, block: str, xy: Sequence[float], direction: tuple[float, float]) -> str:
    """Which way and how far a push goes, as the skill computes it: from the block's centre to the target."""
    x, y = (float(v) for v in obs["objects"][block]["position"][:2])
    distance = math.hypot(float(xy[0]) - x, float(xy[1]) - y)
    return f"{distance:.3g} m {WAY_WORDS[SIDE_OF[direction]]}"


# ------------------------------------------------------------------------------------------------ the rungs
# Each builder takes (obs, cubes): `cubes` are the scene's free graspable cubes (rvlab.agents.ladder._cubes).

def _travel_words(fixture: Mapping[str, Any], metres: float) -> str:
    """A joint's distance as a skill reads it: a drawer's in metres, a lid's in degrees."""
    return f"{metres:.3g} m" if fixture.get("kind") == "drawer" else f"{math.degrees(metres):.0f} degrees"


def open_drawer(obs: Obs, cubes: list[str]) -> Template | None:
    """Open a drawer by pulling its handle.

    Fixture: the first drawer, while closed. Success: is_open(drawer, OPEN_FRACTION); no object moves.
    """
    drawers = [d for d in fixtures_of(obs, "drawer") if not _is_open(obs, d)]
    if not drawers:
        return None
    d = drawers[0]
    f = obs["articulated"][d]
    frac, left = open_fraction_for(f), float(f["limits"][1]) - float(f["joint_position"])
    return (f"Open {d} by its handle: grasp the handle and pull it out along the handle pose's pull_direction "
            f"by {left:.3g} m (the travel it has left; at least {frac:.0%} of its travel is asked), then let go "
            f"and move up.",
            f"{d} is open at least {frac:.0%} of its travel; no object moves.",
            [{"check": "is_open", "obj": d, "fraction": frac}] + _unchanged(obs, []))


def close_drawer(obs: Obs, cubes: list[str]) -> Template | None:
    """Push an open drawer closed.

    Fixture: the first drawer; when none is open, the first one with a start that opens it (the arm pulls it
    out before the first attempt). Success: is_closed(drawer); no object moves.
    """
    drawers = fixtures_of(obs, "drawer")
    if not drawers:
        return None
    d = next((n for n in drawers if _is_open(obs, n)), drawers[0])
    start = {} if _is_open(obs, d) else {"open": [d]}
    return (f"Close {d}{' (it starts pulled out)' if start else ''}: grasp its handle and push it in against "
            f"the handle pose's pull_direction by as far as it is out (robot.get_joint_state({d!r})"
            f"['position'] metres), then let go and move up.",
            f"{d} is closed; no object moves.",
            [{"check": "is_closed", "obj": d}] + _unchanged(obs, []), start)


def lid_carry(fixture: Mapping[str, Any]) -> float:
    """How far (radians) the open rung tells the hand to carry a lid from where it is: the open check's own
    target (`IsOpen.target`: the asked fraction and LID_SETTLE more, never past its limit)."""
    check = {"obj": "", "fraction": open_fraction_for(fixture)}
    return IsOpen().target(check, fixture) - float(fixture["joint_position"])


def open_lid(obs: Obs, cubes: list[str]) -> Template | None:
    """Open a lidded box by lifting its lid by the handle.

    Fixture: the first lidded box, while closed. Success: is_open(box, `open_fraction_for`); no object moves.
    """
    boxes = [b for b in fixtures_of(obs, "lid_box") if not _is_open(obs, b)]
    if not boxes:
        return None
    b = boxes[0]
    f = obs["articulated"][b]
    frac, carry = open_fraction_for(f), lid_carry(f)
    return (f"Open the lid of {b} by its handle: grasp the handle and carry it up round the lid's hinge by "
            f"{_travel_words(f, carry)} (at least {frac:.0%} of its travel is asked: near upright, so it stays "
            f"open), then let go and move up.",
            f"The lid of {b} is open at least {frac:.0%} of its travel; no object moves.",
            [{"check": "is_open", "obj": b, "fraction": frac}] + _unchanged(obs, []))


def close_lid(obs: Obs, cubes: list[str]) -> Template | None:
    """Close an open lid.

    Fixture: the first lidded box; when none is open, the first one with a start that opens it (the arm lifts
    it to where it stays open before the first attempt). Success: is_closed(box); no object moves.
    """
    boxes = fixtures_of(obs, "lid_box")
    if not boxes:
        return None
    b = next((n for n in boxes if _is_open(obs, n)), boxes[0])
    start = {} if _is_open(obs, b) else {"open": [b]}
    return (f"Close the lid of {b}{' (it starts open)' if start else ''}: grasp its handle and carry it down "
            f"round the lid's hinge by the angle it is open (robot.get_joint_state({b!r})['position'] radians) "
            f"and 5 degrees more (the walls stop it), then let go and move up.",
            f"The lid of {b} is closed; no object moves.",
            [{"check": "is_closed", "obj": b}] + _unchanged(obs, []), start)


def push_block(obs: Obs, cubes: list[str]) -> Template | None:
    """Push an object too wide to grasp along the table.

    Object: the first one too wide for the open fingers. Target: up to 10 cm along the first clear direction
    (`push_target`). Success: near_xy(block, target, PUSH_TOL); nothing else moves.
    """
    for block in pushables(obs):
        found = push_target(obs, block)
        if found is not None:
            xy, direction = found
            return (f"Push {block} along the table to {prompts.fmt_vec(xy, 3)} (it is too wide to grasp: no "
                    f"pick_and_place_cube): {_push_words(obs, block, xy, direction)}, with the fingers "
                    f"{PUSH_WIDTH * 100:g} cm apart across the push behind the face opposite the target, in one "
                    f"move_ee_linear; then move back and up.",
                    f"{block} rests within {PUSH_TOL * 100:g} cm of {prompts.fmt_vec(xy, 3)}; nothing else moves.",
                    [{"check": "near_xy", "obj": block, "xy": xy, "tol": PUSH_TOL}] + _unchanged(obs, [block]))
    return None


def turn_cube(obs: Obs, cubes: list[str]) -> Template | None:
    """Turn a cube a quarter turn where it stands.

    Cubes: the first free cube. Success: turned_by(cube, +90 degrees), near_xy(cube, where it stands, 1 cm),
    on_table; nothing else moves.
    """
    if not cubes:
        return None
    c = cubes[0]
    xy = [round(float(v), 4) for v in obs["objects"][c]["position"][:2]]
    return (f"Turn {c} a quarter turn counter-clockwise (+90 degrees) where it stands, at {prompts.fmt_vec(xy, 3)}: "
            f"pick it up and set it back down on the same spot with the hand turned by +90 degrees "
            f"(pick_and_place_cube with target_yaw = its yaw now + {TURN:.4f}).",
            f"{c} is turned by 90 degrees and rests on the table within 1 cm of where it stood; nothing else moves.",
            [{"check": "turned_by", "obj": c, "angle": round(TURN, 4), "tol": 0.1},
             {"check": "near_xy", "obj": c, "xy": xy, "tol": 0.01}, {"check": "on_table", "obj": c, "tol": 0.01}]
            + _unchanged(obs, [c]))


def _cube_shut_in(obs: Obs, cubes: list[str], kind: str) -> Template | None:
    fixtures = fixtures_of(obs, kind)
    if not cubes or not fixtures:
        return None
    c, f = cubes[0], fixtures[0]
    inner = obs["articulated"][f]["interior"]["size"]
    hx, hy = half_extents_xy(obs["objects"][c])
    if 2 * hx > float(inner[0]) or 2 * hy > float(inner[1]):
        return None
    what = f if kind == "drawer" else f"the lid of {f}"
    return (f"Open {what}, put {c} inside {f}, then close {what}: open and close it by its handle (the skills "
            f"that open and close it, where the library has them), and set {c} in while it is open.",
            f"{c} rests inside {f} and {what} is closed; nothing else moves.",
            [{"check": "in_container", "obj": c, "container": f, "state": "closed", "tol": 0.01}]
            + _unchanged(obs, [c]))


def cube_shut_in_drawer(obs: Obs, cubes: list[str]) -> Template | None:
    """Put a cube into a drawer and close it.

    Cubes: the first free cube that fits; fixture: the first drawer. Success: in_container(cube, drawer,
    closed); nothing else moves.
    """
    return _cube_shut_in(obs, cubes, "drawer")


def cube_shut_in_lid_box(obs: Obs, cubes: list[str]) -> Template | None:
    """Open a lidded box, put a cube in, close the lid.

    Cubes: the first free cube that fits; fixture: the first lidded box. Success: in_container(cube, box,
    closed); nothing else moves.
    """
    return _cube_shut_in(obs, cubes, "lid_box")


def cube_against_pushed_block(obs: Obs, cubes: list[str]) -> Template | None:
    """Push a block, then set a cube against one of its faces.

    Object: the first one too wide to grasp, pushed as in `push_block` (any push that fits, the longest first);
    cubes: the first free cube; side: the face of the pushed block where the cube fits (`against_spot`), in
    `AGAINST_SIDES` order over every push before the next face (a stop ahead of the block where any push leaves
    room for one). Success: near_xy(block, target, PUSH_TOL), beside(cube, block, side,
    AGAINST_GAP) and on_table(cube); nothing else moves.
    """
    if not cubes:
        return None
    c = cubes[0]
    found = ((block, xy, direction, AGAINST_SIDES[direction][rank]) for block in pushables(obs)
             for rank in range(4) for xy, direction in push_targets(obs, block))
    for block, xy, direction, side in found:
        if against_spot(obs, block, xy, side, c):
            return (f"Push {block} along the table to {prompts.fmt_vec(xy, 3)} "
                    f"({_push_words(obs, block, xy, direction)}; it is too wide to grasp), then set {c} on the "
                    f"table against {FACE_WORDS[side]}, {AGAINST_GAP * 1000:g} mm from it.",
                    f"{block} rests within {PUSH_TOL * 100:g} cm of {prompts.fmt_vec(xy, 3)}; {c} rests on the "
                    f"table against it on the {side.replace('_', ' ')} side; nothing else moves.",
                    [{"check": "near_xy", "obj": block, "xy": xy, "tol": PUSH_TOL},
                     {"check": "beside", "obj": c, "ref": block, "side": side, "gap": AGAINST_GAP, "tol": 0.01},
                     {"check": "on_table", "obj": c, "tol": 0.01}] + _unchanged(obs, [block, c]))
    return None


PLACE = ("pick_and_place_cube",)
FIXTURE_RUNGS: list[tuple[int, tuple[str, ...], Callable[[Obs, list[str]], Template | None]]] = [
    (2, (), open_drawer), (2, (), close_drawer), (3, (), open_lid), (3, (), close_lid), (4, (), push_block),
    (4, (), turn_cube), (6, PLACE, cube_shut_in_drawer), (7, PLACE, cube_shut_in_lid_box),
    (8, PLACE, cube_against_pushed_block)]
"""(difficulty, skills it builds on, builder), primitives first, then composites; `rvlab.agents.ladder` registers
them in this order. No seed skill opens, pushes or turns: the primitives build on none."""
