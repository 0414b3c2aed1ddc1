"""Relational predicates: a place named by its relation to objects (an offset in a direction, halfway between
two objects, beside one on a side), whose numbers rvlab computes and the writer of the goal never does.

Why: a small model asked for "a few cm closer to the robot" has to compute a coordinate, and gets it wrong (issue
29). Code as Policies is the model: the goal says the relation, these classes compute the point from the
scene (the start observation for the solver's constraint, the final one when judging), so a phrase rule or a
model writes only names, a distance and a direction.

The constraint each declares: a `FixedPoint` for an offset from an object's own start; a `RelativePoint` for a
place measured from other objects (its step from them computed from the start observation), which the solver
makes the fixed point it is when the references stay where they stand, and resolves after them when the same
goal moves one (rvlab.goals.solver). Their `evaluate` always judges against the references' final places.

Directions are the robot's: it stands at the origin looking along +x, so left is +y and right is -y;
`towards_robot` / `away_from_robot` point from the reference point to the robot's base, or away from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from rvlab.goals.args import Arg, tol_arg
from rvlab.goals.constraints import Constraint, FixedPoint
from rvlab.goals.geometry import CheckError, half_extents_xy
from rvlab.goals.predicates import Args, GoalPredicate, register

__all__ = ["BESIDE_GAP", "DIRECTIONS", "Beside", "Between", "OffsetFrom", "RelativePoint", "direction_vector", "target_xy"]

Obs = Mapping[str, Any]
DIRECTIONS = ("left", "right", "towards_robot", "away_from_robot", "+x", "-x", "+y", "-y")
"""Where an offset points; the robot's view (left = +y)."""
DIRECTION_WORDS = {"left": "to the left", "right": "to the right", "towards_robot": "towards the robot",
                   "away_from_robot": "away from the robot", "+x": "along +x", "-x": "along -x",
                   "+y": "along +y", "-y": "along -y"}
BESIDE_GAP = 0.05
"""Beside's default gap between the two sides: room for the gripper's fingers (goals.table.FINGER_CLEARANCE)."""
_FIXED = {"left": (0.0, 1.0), "right": (0.0, -1.0), "+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+y": (0.0, 1.0),
          "-y": (0.0, -1.0)}


@dataclass(frozen=True)
class RelativePoint(Constraint):
    """`obj`'s centre at weights . (final centres of `refs`) + (dx, dy): what an offset from, or a point between,
    objects that the same goal also moves needs (the solver decides the references first)."""
    obj: str
    refs: tuple[str, ...]
    weights: tuple[float, ...]
    dx: float
    dy: float
    tol: float

    def objects(self) -> tuple[str, ...]:
        return (self.obj, *self.refs)


def direction_vector(direction: str, origin_xy: tuple[float, float]) -> tuple[float, float]:
    """The unit vector of `direction` seen from `origin_xy` (towards/away from the robot depends on where)."""
    if direction in _FIXED:
        return _FIXED[direction]
    x, y = origin_xy
    norm = math.hypot(x, y)
    if norm < 1e-9:
        raise CheckError(f"direction {direction}: the reference stands on the robot's base")
    sign = -1.0 if direction == "towards_robot" else 1.0
    return sign * x / norm, sign * y / norm


def _xy(obs: Obs, name: str) -> tuple[float, float]:
    objects = obs.get("objects") or {}
    if name == "box" and obs.get("box"):
        p = obs["box"]["position"]
    elif name in objects:
        p = objects[name]["position"]
    else:
        raise CheckError(f"no object {name!r} in the observation")
    return float(p[0]), float(p[1])


def _reach(o: Mapping[str, Any], u: tuple[float, float]) -> float:
    """How far an object's footprint reaches from its centre in direction u (its axis-aligned extent)."""
    hx, hy = half_extents_xy(o)
    return hx * abs(u[0]) + hy * abs(u[1])


def target_xy(check: Mapping[str, Any], ref_obs: Obs, own_obs: Obs) -> tuple[float, float]:
    """Where a relational check puts its object: references read in `ref_obs`, the object's own start (an
    offset without a reference) in `own_obs`. The one computation the constraint and the evaluation share."""
    name = check["check"]
    if name == "offset":
        ref = check.get("ref")
        base = _xy(own_obs, check["obj"]) if ref in (None, check["obj"]) else _xy(ref_obs, ref)
        ux, uy = direction_vector(check["direction"], base)
        return base[0] + check["d"] * ux, base[1] + check["d"] * uy
    if name == "between":
        (ax, ay), (bx, by), f = _xy(ref_obs, check["a"]), _xy(ref_obs, check["b"]), check["frac"]
        return ax + f * (bx - ax), ay + f * (by - ay)
    if name == "beside":
        base = _xy(ref_obs, check["ref"])
        u = direction_vector(check["side"], base)
        objects = {**(own_obs.get("objects") or {}), **(ref_obs.get("objects") or {})}
        if check["obj"] not in objects or check["ref"] not in objects:
            raise CheckError(f"beside: {check['obj']!r} or {check['ref']!r} is not a movable object here")
        d = _reach(objects[check["obj"]], u) + _reach(objects[check["ref"]], u) + check["gap"]
        return base[0] + d * u[0], base[1] + d * u[1]
    raise AssertionError(name)


def _measure(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    tx, ty = target_xy(a, post, pre)
    x, y = _xy(post, a["obj"])
    err = math.hypot(x - tx, y - ty)
    return err <= a["tol"], f"{a['obj']} is {err:.3f} m from the spot ({tx:.3f}, {ty:.3f}); tol {a['tol']}", \
        {"target_xy": [round(tx, 4), round(ty, 4)], "xy": [round(x, 4), round(y, 4)], "error": round(err, 4)}


def _cm(d: float) -> str:
    return f"{d * 100:g} cm"


class _Relational(GoalPredicate):
    """Shared by the relational predicates: one measure, a fixed point from the start, the robot's words."""
    measure = staticmethod(_measure)
    vocabulary = "relational"
    phrasing_values = {"say": {"left": ("to the left", "left"), "right": ("to the right", "right"),
                               "towards_robot": ("towards the robot", "closer to the robot"),
                               "away_from_robot": ("away from the robot", "further from the robot"),
                               "+x": ("along +x", "in the +x direction"), "-x": ("along -x", "in the -x direction"),
                               "+y": ("along +y", "in the +y direction"), "-y": ("along -y", "in the -y direction")},
                       "from": {"left": ("to the left",), "right": ("to the right",), "towards_robot": ("towards the robot",),
                                "away_from_robot": ("away from the robot",), "+x": ("along +x",), "-x": ("along -x",),
                                "+y": ("along +y",), "-y": ("along -y",)},
                       "side": {"left": ("on its left", "on the left side"), "right": ("on its right", "on the right side"),
                                "towards_robot": ("on the robot's side", "on the side nearer the robot"),
                                "away_from_robot": ("on the far side from the robot", "on the side away from the robot"),
                                "+x": ("on its +x side",), "-x": ("on its -x side",), "+y": ("on its +y side",),
                                "-y": ("on its -y side",)}}
    """The words of a direction (`{direction:say}`; after a reference, `{direction:from}`) and of a side
    (`{side:side}`) in generated phrasings."""

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        try:
            x, y = target_xy(a, _set_down_square(obs, a["obj"]), obs)
        except CheckError:
            return []
        refs = _refs(a)
        if not refs:  # an offset from its own start: fixed
            return [FixedPoint(source, a["obj"], x, y, None, a["tol"])]
        if len(refs) == 2:  # between: f of the way from a to b
            return [RelativePoint(source, a["obj"], refs, (1 - a["frac"], a["frac"]), 0.0, 0.0, a["tol"])]
        base = _xy(obs, refs[0])  # offset or beside: the same step from the reference as target_xy's
        return [RelativePoint(source, a["obj"], refs, (1.0,), x - base[0], y - base[1], a["tol"])]


def _set_down_square(obs: Obs, name: str) -> Obs:
    """The observation with the moved object turned square to the axes, as a pick-and-place sets it down: the
    plan's point is for the footprint the object will have there, which the check measures, not its start's
    (a turned cube reaches up to 1.4 times as far, and `beside` would plan the wrong gap)."""
    objects = dict(obs.get("objects") or {})
    if name not in objects:
        return obs
    objects[name] = {**objects[name], "yaw": 0.0}
    return {**obs, "objects": objects}


def _refs(a: Args) -> tuple[str, ...]:
    """The objects a relational check's point is measured from (none for an offset from the object's start)."""
    if a["check"] == "between":
        return (a["a"], a["b"])
    ref = a.get("ref")
    return () if ref in (None, a["obj"]) else (ref,)


@register
class OffsetFrom(_Relational):
    name, moves = "offset", ("obj",)
    doc = "centre d from ref's centre (its own start when ref is omitted) in direction, any height"
    args = (Arg("obj", "object"), Arg("d", "number", low=0, high=0.5, unit="m"),
            Arg("direction", "axis", axes=DIRECTIONS), Arg("ref", "object", False, None), tol_arg())
    phrasings = {"": ("move {obj} {d:cm} {direction:say}", "shift {obj} {direction:say} by {d:cm}",
                      "nudge {obj} {d:cm} {direction:say}", "put {obj} {d:cm} from {ref} {direction:from}",
                      "place {obj} {d:cm} away from {ref}, {direction:from}"),
                 "direction=left": ("put {obj} {d:cm} to the left of {ref}",),
                 "direction=right": ("put {obj} {d:cm} to the right of {ref}",)}

    def extra_problems(self, a: Args) -> list[str]:
        return ["check offset: 'ref' names another object (omit it for the object's own start)"] \
            if a.get("ref") == a["obj"] else []

    def words(self, a: Args) -> str:
        ref = a.get("ref")
        if ref is None:  # from its own start
            return f"move {a['obj']} {_cm(a['d'])} {DIRECTION_WORDS[a['direction']]}"
        return f"put {a['obj']} {_cm(a['d'])} {DIRECTION_WORDS[a['direction']]} of {ref}"


@register
class Between(_Relational):
    name, moves = "between", ("obj",)
    doc = "centre at frac of the way from a to b (0.5: halfway), any height"
    args = (Arg("obj", "object"), Arg("a", "object"), Arg("b", "object"),
            Arg("frac", "number", False, 0.5, 0, 1), tol_arg())
    phrasings = {"": ("put {obj} {frac:pct} of the way from {a} to {b}",), "frac=0.5": (
        "put {obj} halfway between {a} and {b}", "place {obj} midway between {a} and {b}",
        "put {obj} in the middle between {a} and {b}")}

    def extra_problems(self, a: Args) -> list[str]:
        seen = [a["obj"]]
        for arg in ("a", "b"):  # the first argument that repeats one before it is the one named
            if a[arg] in seen:
                return [f"check between: {arg!r} repeats an object: obj, a and b must be three different objects, "
                        f"got {a['obj']!r}, {a['a']!r}, {a['b']!r}"]
            seen.append(a[arg])
        return []

    def words(self, a: Args) -> str:
        if abs(a["frac"] - 0.5) < 1e-9:
            return f"put {a['obj']} halfway between {a['a']} and {a['b']}"
        return f"put {a['obj']} {a['frac'] * 100:.0f}% of the way from {a['a']} to {a['b']}"


@register
class Beside(_Relational):
    name, moves = "beside", ("obj",)
    doc = "next to ref on side, gap between their sides, any height"
    args = (Arg("obj", "object"), Arg("ref", "object"), Arg("side", "axis", axes=DIRECTIONS),
            Arg("gap", "number", False, BESIDE_GAP, 0, 0.2, unit="m"), tol_arg())
    phrasings = {"": ("put {obj} next to {ref} {side:side}", "place {obj} beside {ref} {side:side}",
                      "put {obj} next to {ref} {side:side}, {gap:cm} between them"),
                 "side=left": ("put {obj} to the left of {ref}",), "side=right": ("put {obj} to the right of {ref}",)}

    def extra_problems(self, a: Args) -> list[str]:
        return [f"check beside: 'ref' is obj itself ({a['obj']!r}): an object cannot be beside itself"] \
            if a["obj"] == a["ref"] else []

    def words(self, a: Args) -> str:
        side = {"left": "on its left", "right": "on its right", "towards_robot": "on the robot's side",
                "away_from_robot": "on the far side from the robot"}.get(a["side"], f"on its {a['side']} side")
        return f"put {a['obj']} next to {a['ref']} {side}"
