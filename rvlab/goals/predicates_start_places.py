"""Places named by where objects stood at the start: where another object was, two objects swapped, a move
closer to or further from another object (two predicates named as a person says them: measured with
qwen2.5-coder:1.5b on generated phrasings, one `towards` with a `way` of closer or further was written only for
words that said "towards", and "8 cm farther from the box" became an offset). One registered class each, in
the request vocabulary.

Why: "swap the red and blue cubes", "put the cylinder where the green cube was", "move the red cube 10 cm
closer to the box" are everyday requests whose every number is a start position. Without these classes a small
model has to copy coordinates out of the prompt (or compute a unit vector): the swap of the `phrasings`
recording was asked three times and became critic-only, and the goal generator could not draw such a goal at
all, so no generated phrasing said one (issue 29). Code as Policies is the model: the goal says the relation,
rvlab reads the start scene.

Every point here is computed from the start observation alone, so each constraint is a `FixedPoint` the solver
places like any written spot (a swap is two, which the move sequencer orders through a free spot). Evaluation
reads the same start points (`pre`), so what is judged is what was planned.

API: `InPlaceOf` ("in_place_of"), `Swap` ("swap"), `CloserTo` ("closer_to"), `FurtherFrom` ("further_from"),
`start_xy(obs, name)`,
`place_of(obs, obj, ref)`.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any, Callable, ClassVar, Mapping

from rvlab.goals.args import Arg, tol_arg
from rvlab.goals.constraints import Constraint, FixedPoint
from rvlab.goals.geometry import CheckError
from rvlab.goals.predicates_base import Args, GoalPredicate, register

__all__ = ["CloserTo", "FurtherFrom", "InPlaceOf", "Swap", "place_of", "start_xy"]

Obs = Mapping[str, Any]
VOCABULARY = "relational"
"""Listed where the relational predicates are: the request prompt and its schema (goals.vocabulary)."""


def start_xy(obs: Obs, name: str) -> tuple[float, float]:
    """Where `name` stands in `obs` (a movable object or the box), on the table."""
    p = _position(obs, name)
    return float(p[0]), float(p[1])


def _position(obs: Obs, name: str) -> Any:
    objects = obs.get("objects") or {}
    if name == "box" and obs.get("box"):
        return obs["box"]["position"]
    if name in objects:
        return objects[name]["position"]
    raise CheckError(f"no object {name!r} in the observation")


def place_of(obs: Obs, obj: str, ref: str) -> Spot:
    """Where `obj` stands when it takes `ref`'s place in `obs`: ref's x, y, and obj's centre at the level ref's
    bottom stood on (the table, or what ref rested on), so the place taken is ref's and not a spot on top of it."""
    objects = obs.get("objects") or {}
    if obj not in objects or ref not in objects:
        raise CheckError(f"no movable object {obj if obj not in objects else ref!r} in the observation")
    p, bottom = objects[ref]["position"], float(objects[ref]["position"][2]) - float(objects[ref]["size"][2]) / 2
    return float(p[0]), float(p[1]), round(bottom + float(objects[obj]["size"][2]) / 2, 4)


def _movable(pred: str, arg: str, a: Args) -> list[str]:
    return [f"check {pred}: {arg!r} names the box, which does not move; name a movable object"] \
        if a.get(arg) == "box" else []


Spot = tuple[float, float, "float | None"]
Targets = Callable[[Args, Obs], "list[tuple[str, Spot]]"]
"""A check, the start observation -> (object, the spot it must end at: x, y and a centre height or None for
any) for each object it moves."""


def _measure(targets: Targets, a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    """Every object within tol of its spot, the spots read from the start (`pre`)."""
    passed, parts, measured = True, [], {}
    try:
        for name, (tx, ty, tz) in targets(a, pre):
            x, y, z = (float(v) for v in _position(post, name))
            err = math.hypot(x - tx, y - ty) if tz is None else math.dist((x, y, z), (tx, ty, tz))
            passed = passed and err <= a["tol"]
            said = f"({tx:.3f}, {ty:.3f})" if tz is None else f"({tx:.3f}, {ty:.3f}, {tz:.3f})"
            parts.append(f"{name} is {err:.3f} m from {said}")
            measured[name] = {"target": [round(v, 4) for v in (tx, ty) + (() if tz is None else (tz,))],
                              "position": [round(x, 4), round(y, 4), round(z, 4)], "error": round(err, 4)}
    except CheckError as exc:
        return False, str(exc), measured
    return passed, "; ".join(parts) + f"; tol {a['tol']}", measured


def _measured(cls: type[_StartPlace]) -> type[_StartPlace]:
    """The class's `measure`, one function read from its own `targets` (the registry's table holds it)."""
    cls.measure = staticmethod(partial(_measure, cls.targets))
    return cls


class _StartPlace(GoalPredicate):
    """Shared: spots read from the start scene (`targets`), fixed points, judged against the same spots; `pair`,
    the two object arguments that must be two movable objects (`same`: what to write instead)."""
    pair: ClassVar[tuple[str, str]] = ()  # type: ignore[assignment]
    same: ClassVar[str] = ""

    def extra_problems(self, a: Args) -> list[str]:
        if not self.pair:
            return []
        x, y = self.pair
        if a[x] == a[y]:
            return [f"check {self.name}: {x!r} and {y!r} are the same object ({a[x]!r}): {self.same}"]
        return _movable(self.name, x, a) + _movable(self.name, y, a)
    vocabulary = VOCABULARY
    example = "place"  # each object set down at a spot rvlab computes: the planner's placing example fits
    targets: ClassVar[Targets]

    def scene_problems(self, a: Args, obs: Obs) -> list[str]:
        try:
            type(self).targets(a, obs)
        except CheckError as exc:
            return [f"check {self.name}: {exc}"]
        return []

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        try:
            spots = type(self).targets(a, obs)
        except CheckError:  # a check the scene cannot hold fixes nothing (evaluation names why)
            return []
        return [FixedPoint(source, name, x, y, z, a["tol"]) for name, (x, y, z) in spots]


@register
@_measured
class InPlaceOf(_StartPlace):
    name, moves = "in_place_of", ("obj", "ref")  # ref moves too: it makes room
    doc = "obj takes the place ref stood in at the start (so ref must make room)"
    args = (Arg("obj", "object"), Arg("ref", "object"), tol_arg())
    phrasings = {"": ("put {obj} where {ref} was", "move {obj} to where {ref} stood", "put {obj} in {ref}'s place",
                      "move {obj} to the spot {ref} started on")}

    pair, same = ("obj", "ref"), "name the object whose start spot it takes"

    @staticmethod
    def targets(a: Args, pre: Obs) -> list[tuple[str, Spot]]:
        return [(a["obj"], place_of(pre, a["obj"], a["ref"]))]

    def words(self, a: Args) -> str:
        return f"put {a['obj']} where {a['ref']} was"


@register
@_measured
class Swap(_StartPlace):
    name, moves = "swap", ("a", "b")
    doc = "a and b swap places: each ends where the other stood at the start"
    args = (Arg("a", "object"), Arg("b", "object"), tol_arg())
    phrasings = {"": ("swap {a} and {b}", "swap {a} with {b}", "switch the places of {a} and {b}",
                      "exchange {a} and {b}", "let {a} and {b} trade places")}

    pair, same = ("a", "b"), "name two objects"

    @staticmethod
    def targets(a: Args, pre: Obs) -> list[tuple[str, Spot]]:
        return [(a["a"], place_of(pre, a["a"], a["b"])), (a["b"], place_of(pre, a["b"], a["a"]))]

    def words(self, a: Args) -> str:
        return f"swap {a['a']} and {a['b']}"


class _AlongLine(_StartPlace):
    """Moved d from its start along the line to ref's start; `sign` +1 closer, -1 further."""
    moves = ("obj",)
    sign: ClassVar[float]
    way: ClassVar[str]
    args = (Arg("obj", "object"), Arg("ref", "object", box=True), Arg("d", "number", low=0, high=0.5, unit="m"),
            tol_arg())

    def involved(self, a: Args, obs: Obs) -> list[str]:
        return [a["obj"]]  # the reference's start is read, never its final place (and it may be the box)

    def extra_problems(self, a: Args) -> list[str]:
        if a["obj"] == a["ref"]:
            return [f"check {self.name}: 'ref' is obj itself ({a['obj']!r}): name the object it moves {self.way}"]
        return _movable(self.name, "obj", a)

    @classmethod
    def targets(cls, a: Args, pre: Obs) -> list[tuple[str, Spot]]:  # type: ignore[override]
        (ox, oy), (rx, ry) = start_xy(pre, a["obj"]), start_xy(pre, a["ref"])
        dist = math.hypot(rx - ox, ry - oy)
        if dist < 1e-9:
            raise CheckError(f"{a['obj']!r} and {a['ref']!r} start at one spot: no direction between them")
        if cls.sign > 0 and a["d"] >= dist:
            raise CheckError(f"{a['obj']!r} is only {dist * 100:.1f} cm from {a['ref']!r}; it cannot move "
                             f"{a['d'] * 100:g} cm closer")
        return [(a["obj"], (ox + cls.sign * a["d"] * (rx - ox) / dist, oy + cls.sign * a["d"] * (ry - oy) / dist,
                            None))]

    def words(self, a: Args) -> str:
        ref = "the box" if a["ref"] == "box" else a["ref"]
        return f"move {a['obj']} {a['d'] * 100:g} cm {self.way} {ref}"


@register
@_measured
class CloserTo(_AlongLine):
    name, sign, way = "closer_to", 1.0, "closer to"
    doc = "centre moved d from its start straight towards ref's start (ref may be the box), any height"
    phrasings = {"": ("move {obj} {d:cm} closer to {ref}", "bring {obj} {d:cm} nearer to {ref}",
                      "move {obj} {d:cm} towards {ref}")}


@register
@_measured
class FurtherFrom(_AlongLine):
    name, sign, way = "further_from", -1.0, "further from"
    doc = "centre moved d from its start straight away from ref's start (ref may be the box), any height"
    phrasings = {"": ("move {obj} {d:cm} further from {ref}", "move {obj} {d:cm} further away from {ref}",
                      "pull {obj} {d:cm} farther from {ref}")}
