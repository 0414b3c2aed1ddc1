"""Generated goals whose places are where objects started: a swap, one object put where another was (which goes
elsewhere, by an offset said or unsaid), a move closer to or further from another object
(rvlab.goals.predicates_start_places). No check of these goals writes a coordinate: every place is a relation.

Why a generator of its own: `draw_goal` builds each witness from free spots, neighbours and supports, so it
never drew two objects in each other's start places or an object at a spot another one leaves; no generated
phrasing said "swap", and the words bench could not show how the model (or the rules) read one (issue 29). A
witness here is the start scene with those moves made (each object set down square on the table), every moved
object clear of the rest by the fingers' room (`rvlab.goals.generate.clear_spot`, as `draw_goal`'s witnesses
are), so the goal is satisfiable by construction; an `unchanged` guard over the rest is added to a share of
draws.

API: `draw_start_place_goal(rng) -> DrawnGoal` (a goal with a witness, on one of `rvlab.goals.generate.SCENES`).
"""

from __future__ import annotations

import random
from typing import Any

from rvlab.goals.generate import SCENES, DrawnGoal, clear_spot
from rvlab.goals.geometry import CheckError
from rvlab.goals.observe import moved_to, seeded_observation
from rvlab.goals.plausible import collisions
from rvlab.goals.predicates import REGISTRY, normalize
from rvlab.goals.predicates_relational import DIRECTIONS, target_xy
from rvlab.goals.predicates_start_places import place_of
from rvlab.goals.state import Placement
from rvlab.goals.table import WORKSPACE_X, WORKSPACE_Y

__all__ = ["KINDS", "draw_start_place_goal"]

KINDS = ("swap", "in_place_of", "closer_to", "further_from")
DISTANCES = (0.04, 0.05, 0.06, 0.08, 0.1)  # a move closer to / further from another object
GUARD_SHARE = 0.5  # of the draws: everything else is kept
BOX_SHARE = 0.3  # of the moves closer to or further from, on a scene with the box: from the box


def _on_table(obs: dict[str, Any], name: str) -> bool:
    o = obs["objects"][name]
    return abs(o["position"][2] - o["size"][2] / 2) < 1e-3


def _free_spot(rng: random.Random, place: Placement, obj: str) -> list[float] | None:
    h = place.start["objects"][obj]["size"][2]
    for _ in range(40):
        x, y = round(rng.uniform(*WORKSPACE_X), 2), round(rng.uniform(*WORKSPACE_Y), 2)
        if clear_spot(place, obj, x, y):
            return [x, y, h / 2]
    return None


def _offset(rng: random.Random, place: Placement, obj: str) -> tuple[dict[str, Any], list[float]] | None:
    """An offset of `obj` from its own start to a spot clear of the decided objects, and that spot."""
    check = {"check": "offset", "obj": obj, "d": rng.choice(DISTANCES + (0.12, 0.15)),
             "direction": rng.choice(DIRECTIONS)}
    norm, problems = normalize(check, list(place.start["objects"]))
    if problems:
        return None
    x, y = (round(v, 4) for v in target_xy(norm, place.start, place.start))
    if not clear_spot(place, obj, x, y):
        return None
    return check, [x, y, place.start["objects"][obj]["size"][2] / 2]


def _witness(rng: random.Random, obs: dict[str, Any], kind: str, names: list[str]
             ) -> tuple[list[dict[str, Any]], dict[str, list[float]]] | None:
    """The checks of one start-place relation and the final centres of what it moves; None if no room."""
    standing = [n for n in names if _on_table(obs, n)]
    if len(standing) < 2:
        return None
    a, b = rng.sample(standing, 2)
    if kind == "swap":
        return [{"check": "swap", "a": a, "b": b}], {a: list(place_of(obs, a, b)), b: list(place_of(obs, b, a))}
    if kind == "in_place_of":  # b makes room (moved by a said offset, or set aside unsaid), a takes b's place
        rest = {n: list(obs["objects"][n]["position"]) for n in names if n not in (a, b)}
        place = Placement(obs, {**rest, a: list(place_of(obs, a, b))})
        checks: list[dict[str, Any]] = [{"check": "in_place_of", "obj": a, "ref": b}]
        if rng.random() < 0.5:  # where b goes is said too, as a move from where it stands
            said = _offset(rng, place, b)
            if said is None:
                return None
            checks.append(said[0])
            return checks, {a: list(place_of(obs, a, b)), b: said[1]}
        spot = _free_spot(rng, place, b)
        return None if spot is None else (checks, {a: list(place_of(obs, a, b)), b: spot})
    if obs.get("box") and rng.random() < BOX_SHARE:
        b = "box"
    check = {"check": kind, "obj": a, "ref": b, "d": rng.choice(DISTANCES)}
    norm, problems = normalize(check, names + (["box"] if obs.get("box") else []))
    if problems:
        return None
    try:
        ((_, (x, y, _z)),) = REGISTRY[kind].targets(norm, obs)  # type: ignore[attr-defined]
    except CheckError:  # a move closer that would pass its reference: drawn again
        return None
    rest = {n: list(obs["objects"][n]["position"]) for n in names if n != a}
    x, y = round(x, 4), round(y, 4)
    if not clear_spot(Placement(obs, rest), a, x, y):
        return None
    return [check], {a: [x, y, obs["objects"][a]["size"][2] / 2]}


def draw_start_place_goal(rng: random.Random, scenes: tuple[str, ...] = SCENES) -> DrawnGoal:
    """A random goal of one start-place relation (a swap, a place taken, a move closer or further) on a random
    seeded layout, with its witness, sometimes with everything else kept."""
    while True:
        scene, seed = rng.choice(scenes), rng.randrange(1_000_000)
        obs = seeded_observation(scene, seed)
        names = list(obs["objects"])
        found = _witness(rng, obs, rng.choice(KINDS), names)
        if found is None:
            continue
        checks, witness = found
        post = moved_to(obs, witness)
        if collisions(post):
            continue
        if rng.random() < GUARD_SHARE and len(names) > len(witness):
            checks.append({"check": "unchanged", "except": list(witness)})
        valid = [normalize(c, names + (["box"] if obs.get("box") else [])) for c in checks]
        if any(problems for _, problems in valid):
            continue
        checks = [c for c, _ in valid]
        if not all(REGISTRY[c["check"]].evaluate(c, obs, post).passed for c in checks):
            continue
        return DrawnGoal(scene, seed, obs, checks, witness, list(witness))
