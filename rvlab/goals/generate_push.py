"""Generated goals that push an object too wide to grasp (issue 31): the workshop's block across the reachable
table, to a spot where a cube no check names stands, with a cube set down near a fixture beside it.

Why a generator of its own: `draw_goal`'s witnesses are what the seed skill's pick-and-place reaches, a free
spot kept 5 cm from the workspace's edge with the fingers' room all round, so it never drew a push towards the
robot's edge of the table, a spot a cube stands on, a written point its witness is only within tolerance of, or
a cube in front of a closed drawer; the solver refused those and nothing showed it. A witness here is what a
push reaches: the object's centre anywhere in the workspace (`rvlab.sim.scene.WORKSPACE_X` / `_Y`, no margin:
the hand pushes from the far face), never off the table, clear of every other body and of each fixture as it
stands (no check here moves a joint); a straight push's swept path clear as well. A cube that stood where the
push ends is set aside in the witness to a free spot (no check names it: the person did not say where it
goes). A written point lies within half its tolerance of the witness, so the witness meets the check with the
solver's own reserve (`GoalPredicate.tightened`).

API: `draw_push_goal(rng) -> DrawnGoal` (a goal with a witness, on a scene of `FIXTURE_SCENES`).
"""

from __future__ import annotations

import math
import random
from typing import Any

from rvlab.goals.generate import FIXTURE_SCENES, DrawnGoal
from rvlab.goals.geometry import pushed_only
from rvlab.goals.observe import moved_to, seeded_observation
from rvlab.goals.plausible import collisions, lifted_pushed, unsupported
from rvlab.goals.predicates import REGISTRY, normalize
from rvlab.goals.state import footprint
from rvlab.goals.table import FINGER_CLEARANCE, WORKSPACE_X, WORKSPACE_Y, fixture_footprints

__all__ = ["draw_push_goal"]

GAP = 0.005  # the least room a pushed witness keeps from any other body (the push's own error is a few mm)
PUSH_TOLS = (0.01, 0.02, 0.02, 0.03)
DIRECTIONS = ((-1.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.0, -1.0))
CUBE_MARGIN = 0.05  # a cube's witness spot keeps the seed skill's margin from the workspace's edge
NEAR_FIXTURE = (0.005, 0.05)  # how far from a fixture's body a cube's spot beside it lies


def _rects(obs: dict[str, Any], at: dict[str, list[float]], skip: set[str]) -> list[tuple[float, float, float, float]]:
    """(x, y, hx, hy) of every body but `skip`, where `at` puts it (square to the axes once moved), and of every
    fixture as it stands."""
    rows = []
    for n, o in obs["objects"].items():
        if n in skip:
            continue
        half = (o["size"][0] / 2, o["size"][1] / 2) if n in at else footprint(o)
        p = at.get(n, o["position"])
        rows.append((p[0], p[1], half[0], half[1]))
    still = list(obs.get("articulated") or {})
    return rows + [(r.x, r.y, r.hx, r.hy) for r in fixture_footprints(obs, still)]


def _clear(rects: list[tuple[float, float, float, float]], x: float, y: float, hx: float, hy: float,
           room: tuple[float, float]) -> bool:
    return all(abs(x - rx) >= rhx + hx + room[0] or abs(y - ry) >= rhy + hy + room[1] for rx, ry, rhx, rhy in rects)


def _in_workspace(x: float, y: float, margin: float = 0.0) -> bool:
    return WORKSPACE_X[0] + margin <= x <= WORKSPACE_X[1] - margin and WORKSPACE_Y[0] + margin <= y <= WORKSPACE_Y[1] - margin


def _written(rng: random.Random, xy: list[float], tol: float) -> list[float]:
    """A point within half of `tol` of the witness `xy` (the solver plans to half the tolerance)."""
    r, a = rng.uniform(0.0, tol / 2 * 0.95), rng.uniform(0.0, 2 * math.pi)
    return [round(xy[0] + r * math.cos(a), 4), round(xy[1] + r * math.sin(a), 4)]


def _push_target(rng: random.Random, obs: dict[str, Any], obj: str, kind: str
                 ) -> tuple[list[float], str | None, list[float] | None] | None:
    """(the pushed object's witness centre, a cube that stood there, that cube's spot aside) or None."""
    o = obs["objects"][obj]
    sx, sy = float(o["position"][0]), float(o["position"][1])
    hx, hy = o["size"][0] / 2, o["size"][1] / 2
    if kind == "push":  # a straight push along an axis, its swept path clear
        (dx, dy), dist = rng.choice(DIRECTIONS), rng.choice((0.03, 0.05, 0.07, 0.1, 0.12, 0.15))
        x, y = round(sx + dx * dist, 4), round(sy + dy * dist, 4)
        rects = _rects(obs, {}, {obj})
        sweep = ((sx + x) / 2, (sy + y) / 2, abs(x - sx) / 2 + hx, abs(y - sy) / 2 + hy)
        ok = _in_workspace(x, y) and _clear(rects, *sweep, (GAP, GAP))
        return ([x, y], None, None) if ok else None
    if kind == "anywhere":
        x, y = round(rng.uniform(*WORKSPACE_X), 2), round(rng.uniform(*WORKSPACE_Y), 2)
        return ([x, y], None, None) if _clear(_rects(obs, {}, {obj}), x, y, hx, hy, (GAP, GAP)) else None
    cubes = [n for n, q in obs["objects"].items() if n != obj and not pushed_only(q)]  # "occupied"
    if not cubes:
        return None
    c = rng.choice(cubes)
    cp = obs["objects"][c]["position"]
    x, y = round(cp[0] + rng.uniform(-0.01, 0.01), 4), round(cp[1] + rng.uniform(-0.01, 0.01), 4)
    if not (_in_workspace(x, y) and _clear(_rects(obs, {}, {obj, c}), x, y, hx, hy, (GAP, GAP))):
        return None
    ch = obs["objects"][c]["size"]
    for _ in range(30):  # the cube set aside: a free spot the seed skill reaches, clear of the pushed one too
        ax, ay = round(rng.uniform(*WORKSPACE_X), 2), round(rng.uniform(*WORKSPACE_Y), 2)
        if _in_workspace(ax, ay, CUBE_MARGIN) and \
                _clear(_rects(obs, {obj: [x, y]}, {c}), ax, ay, ch[0] / 2, ch[1] / 2, FINGER_CLEARANCE):
            return [x, y], c, [ax, ay, ch[2] / 2]
    return None


def _near_fixture(rng: random.Random, obs: dict[str, Any], cube: str, at: dict[str, list[float]]) -> list[float] | None:
    """A spot for `cube` beside a fixture's body (in front of a drawer, where it would slide, included), clear of
    everything by the fingers' room."""
    bodies = fixture_footprints(obs, list(obs.get("articulated") or {}))
    if not bodies:
        return None
    r = rng.choice(bodies)
    q = obs["objects"][cube]["size"]
    axis, sign = rng.choice((0, 1)), rng.choice((1.0, -1.0))
    off = rng.uniform(*NEAR_FIXTURE)
    c = [r.x, r.y]
    c[axis] += sign * ((r.hx, r.hy)[axis] + q[axis] / 2 + off)
    c[1 - axis] += rng.uniform(-1.0, 1.0) * (r.hx, r.hy)[1 - axis]
    x, y = round(c[0], 2), round(c[1], 2)
    if _in_workspace(x, y, CUBE_MARGIN) and _clear(_rects(obs, at, {cube}), x, y, q[0] / 2, q[1] / 2, FINGER_CLEARANCE):
        return [x, y, q[2] / 2]
    return None


def draw_push_goal(rng: random.Random, scenes: tuple[str, ...] = FIXTURE_SCENES) -> DrawnGoal:
    """A random satisfiable goal that pushes an object too wide to grasp (and, for half of them, sets a cube down
    near a fixture): a witness as the module says, and checks true in it (a point within tolerance, the object
    on the table, others kept where they are)."""
    while True:
        scene, seed = rng.choice(scenes), rng.randrange(1_000_000)
        obs = seeded_observation(scene, seed)
        pushed = [n for n, o in obs["objects"].items() if pushed_only(o)]
        if not pushed:
            continue
        obj = rng.choice(pushed)
        found = _push_target(rng, obs, obj, rng.choice(("push", "push", "anywhere", "occupied")))
        if found is None:
            continue
        xy, aside, spot = found
        witness = {obj: [xy[0], xy[1], obs["objects"][obj]["size"][2] / 2]}
        if aside and spot:
            witness[aside] = spot
        tol = rng.choice(PUSH_TOLS)
        checks: list[dict[str, Any]] = [{"check": "near_xy", "obj": obj, "xy": _written(rng, xy, tol), "tol": tol}]
        if rng.random() < 0.3:
            checks.append({"check": "on_table", "obj": obj})
        movers = [obj]
        cubes = [n for n, o in obs["objects"].items() if not pushed_only(o) and n not in witness]
        if cubes and rng.random() < 0.5:
            cube = rng.choice(cubes)
            near = _near_fixture(rng, obs, cube, witness)
            if near is not None:
                witness[cube] = near
                movers.append(cube)
                checks.append({"check": "near_xy", "obj": cube, "xy": _written(rng, near[:2], 0.01), "tol": 0.01})
        rest = [n for n in obs["objects"] if n not in witness]
        if rest and rng.random() < 0.5:
            checks.append({"check": "unchanged", "objs": rng.sample(rest, rng.randint(1, len(rest)))})
        post = moved_to(obs, witness)
        if collisions(post) or unsupported(post) or lifted_pushed(post):
            continue
        names = list(obs["objects"])
        normal = []
        for c in checks:
            norm, problems = normalize(c, names)
            if problems:
                break
            normal.append(norm)
        else:
            if all(REGISTRY[c["check"]].evaluate(c, obs, post).passed for c in normal) and \
                    not all(REGISTRY[c["check"]].evaluate(c, obs, obs).passed for c in normal):
                return DrawnGoal(scene, seed, obs, normal, witness, movers)
