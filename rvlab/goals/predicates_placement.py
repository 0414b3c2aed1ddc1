"""The placement predicates: where objects end up (at a point, on another object, in the box, in a row, spaced,
in order, kept, lifted, at a height, on the table, in a tower), one registered class each.

Each class owns its arguments, `evaluate` (measured by rvlab.goals.geometry), the objects it moves and keeps, where
it puts them to rest, the constraint it puts on the final state (rvlab.goals.constraints), its written point and
how that point moves with a layout, its words, phrasings and the planner's example that fits it. The base class
and the registry are rvlab.goals.predicates_base; callers read them all through rvlab.goals.predicates, which
imports this module first, so these are registered first and in this order (the vocabulary's order).
"""

from __future__ import annotations

from typing import Any, ClassVar, Sequence

from rvlab.goals import geometry as geo
from rvlab.goals.args import Arg
from rvlab.goals.constraints import (Aligned, AtHeight, Constraint, FixedPoint, Inside, Kept, Offset, OnTable,
                                     Ordered, Raised, RestsOn)
from rvlab.goals.predicates_base import (PLAN_MARGIN, Args, GoalPredicate, Obs, RestPlace, SkillWords, _and,
                                         _names, _point, _tol, _xyz, register)

__all__ = ["AlignedRow", "At", "HeightOf", "InBox", "Lifted", "NearXY", "OnTableRest", "OnTop", "Order", "Spacing",
           "Stack", "Unchanged"]


class _AtPoint(GoalPredicate):
    """A centre at a point the check writes out (`point_arg`: [x, y] or [x, y, z]). The point is read in one
    place, `named_point`, from which the fixed-point constraint and the words follow."""

    point_arg: ClassVar[str]
    moves = ("obj",)
    example = "place"
    phrasings = {"": ("put {obj} at {xyz:xyz}", "move {obj} so that its centre is at {xyz:xyz}", "move {obj} to {xy:xy}",
                      "put {obj} at {xy:xy}", "place {obj} at the spot {xy:xy}", "{obj} goes to {xy:xy}")}

    def named_point(self, a: Args) -> tuple[float, ...] | None:
        return _point(a.get(self.point_arg), 3 if self.point_arg == "xyz" else 2)

    def with_point_moved(self, a: Args, dx: float, dy: float) -> dict[str, Any]:
        out = dict(a)
        if self.named_point(a) is not None:  # a malformed point is left as written (validation names it)
            out[self.point_arg] = geo.shifted_xy(a[self.point_arg], dx, dy)
        return out

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        point = self.named_point(a)
        if point is None:  # a check that did not validate fixes nothing (validation names it)
            return []
        return [FixedPoint(source, a["obj"], point[0], point[1], point[2] if len(point) > 2 else None, a["tol"])]

    def words(self, a: Args) -> str:
        return f"put {a['obj']} at ({_xyz(a[self.point_arg])})"


@register
class At(_AtPoint):
    name, doc, point_arg = "at", "centre within tol of xyz", "xyz"
    naming = SkillWords("place", "set objects with their centres at target x, y, z positions", 6)
    args = (Arg("obj", "object"), Arg("xyz", "xyz"), _tol())
    measure = staticmethod(geo.at)


@register
class NearXY(_AtPoint):
    name, doc, point_arg = "near_xy", "centre within tol of xy, any height", "xy"
    naming = SkillWords("place", "set objects down at target x, y positions on the table", 7)
    args = (Arg("obj", "object"), Arg("xy", "xy"), _tol())
    measure = staticmethod(geo.near_xy)


@register
class OnTop(GoalPredicate):
    name, doc, moves = "on_top", "a rests on b (b may be a list: a rests across all)", ("a",)
    naming = SkillWords("stack", "set one object centred on top of another", 1)
    example = "stack"
    args = (Arg("a", "object"), Arg("b", "object_or_objects"), _tol())
    phrasings = {"": ("put {a} on {b}", "stack {a} on top of {b}", "place {a} onto {b}", "set {a} down on {b}"),
                 "b+": ("put {a} on {b}, resting across them", "lay {a} across {b}")}
    measure = staticmethod(geo.on_top)

    def extra_problems(self, a: Args) -> list[str]:
        if a["a"] in _names(a["b"]):
            return [f"check on_top: an object cannot rest on itself ({a['a']!r})"]
        return []

    def rests(self, a: Args) -> list[tuple[str, RestPlace]]:
        return [(str(a.get("a")), RestPlace("on", f"on_top(a={a.get('a')}, b={a.get('b')})"))]

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [RestsOn(source, a["a"], tuple(_names(a["b"])), a["tol"])]

    def words(self, a: Args) -> str:
        return f"put {a['a']} on {_and(_names(a['b']))}"


@register
class InBox(GoalPredicate):
    name, doc, moves, needs_box = "in_box", "obj lies inside the box", ("obj",), True
    naming = SkillWords("put_in_box", "put objects into the open box, each at its own spot", 2)
    example = "box"
    args = (Arg("obj", "object"), _tol())
    phrasings = {"": ("put {obj} in the box", "drop {obj} into the box", "place {obj} inside the box",
                      "{obj} goes in the box")}
    measure = staticmethod(geo.in_box)

    def rests(self, a: Args) -> list[tuple[str, RestPlace]]:
        return [(str(a.get("obj")), RestPlace("box", f"in_box(obj={a.get('obj')})"))]

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [Inside(source, a["obj"], "box", a["tol"])]

    def words(self, a: Args) -> str:
        return f"put {a['obj']} in the box"


@register
class AlignedRow(GoalPredicate):
    name, doc, moves = "aligned", "a straight row along axis", ("objs",)
    naming = SkillWords("arrange", "arrange objects in a straight row", 3)
    row_example = "line"
    args = (Arg("objs", "objects", min_items=2), Arg("axis", "axis"), _tol())
    measure = staticmethod(geo.aligned)
    phrasings = {"": ("line up {objs} in a row along {axis:axis}", "put {objs} in a straight line along {axis:axis}")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [Aligned(source, tuple(a["objs"]), a["axis"], a["tol"])]

    def words(self, a: Args) -> str:
        return f"line up {_and(a['objs'])} in a row along {a['axis']}"


@register
class Spacing(GoalPredicate):
    name, doc, moves = "spacing", "neighbours in list order d apart", ("objs",)
    naming = SkillWords("arrange", "keep objects evenly spaced", 4)
    row_example = "line"
    args = (Arg("objs", "objects", min_items=2), Arg("d", "number", low=0, high=0.5, unit="m"), _tol(),
            Arg("axis", "axis", False, None))
    measure = staticmethod(geo.spacing)
    phrasings = {"": ("space {objs} {d:cm} apart along {axis:axis}, in that order",
                      "space {objs} {d:cm} apart, in that order",
                      "set {objs} one after another along {axis:axis}, neighbours {d:cm} apart",
                      "put {objs} so that each is {d:cm} from the next, in that order")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        objs = a["objs"]
        return [Offset(source, p, q, a["d"], a.get("axis"), a["tol"]) for p, q in zip(objs, objs[1:])]

    def words(self, a: Args) -> str:
        along = f" along {a['axis']}" if a.get("axis") else ""
        return f"space {_and(a['objs'])} {a['d'] * 100:g} cm apart{along}, in that order"


@register
class Order(GoalPredicate):
    name, doc, moves = "order", "coordinate on axis increases in list order", ("objs",)
    naming = SkillWords("arrange", "order objects along an axis", 5)
    row_example = "line"
    args = (Arg("objs", "objects", min_items=2), Arg("axis", "axis", axes=("x", "y", "z")),
            Arg("min_gap", "number", False, 0.01, 0, 0.5, unit="m"))
    measure = staticmethod(geo.order)
    phrasings = {"": ("order {objs} by increasing {axis}", "arrange {objs} in order of increasing {axis}",
                      "order {objs} by increasing {axis}, each at least {min_gap:cm} beyond the one before",
                      "arrange {objs} by increasing {axis}, neighbours at least {min_gap:cm} apart along it"),
                 "axis=y": ("arrange {objs} from right to left, in that order",
                            "arrange {objs} from right to left, each at least {min_gap:cm} further left than the last"),
                 "axis=z": ("order {objs} by height, the lowest first",
                            "order {objs} by height, each centre at least {min_gap:cm} above the one before")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        objs = a["objs"]
        return [Ordered(source, p, q, a["axis"], a["min_gap"]) for p, q in zip(objs, objs[1:])]

    def tightened(self, a: Args) -> dict[str, Any]:
        return {**a, "min_gap": float(a["min_gap"]) + PLAN_MARGIN / 2}

    def words(self, a: Args) -> str:
        return f"order {_and(a['objs'])} by increasing {a['axis']}"


@register
class Unchanged(GoalPredicate):
    name, doc, goal = "unchanged", "objs (or all but except) did not move", False
    always_extra_problems = True  # says what it needs (objs or except) even beside other problems
    args = (Arg("objs", "objects", False, None), Arg("except", "objects", False, None), _tol())
    measure = staticmethod(geo.unchanged)
    phrasings = {"": ("don't move {objs}", "leave {objs} alone", "everything but {except} stays where it is",
                      "move nothing except {except}"), "objs-": ("keep {objs} where it is", "{objs} stays put"),
                 "objs+": ("keep {objs} where they are",),  # "rest": when `except` is all that the goal moves
                 "rest": ("everything else stays", "don't move anything else", "keep the rest where it is")}

    def extra_problems(self, a: Args) -> list[str]:
        if not a.get("objs") and "except" not in a:
            return ["check unchanged: give 'objs' (objects that must not move) or 'except' "
                    "(every other object must not move)"]
        return []

    def keeps(self, a: Args, name: str) -> bool:
        return geo.unchanged_keeps(a, name)

    def involved(self, a: Args, obs: Obs) -> list[str]:
        return geo.unchanged_objs(a, obs)

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [Kept(source, tuple(geo.unchanged_objs(a, obs)), a["tol"])]

    def words_beside(self, a: Args, moved: Sequence[str]) -> str:
        if not a.get("objs") and moved and set(a.get("except") or []) == set(moved):
            return "everything else stays"
        return self.words(a)

    def words(self, a: Args) -> str:
        if a.get("objs"):
            one = len(a["objs"]) == 1
            return f"{_and(a['objs'])} {'stays where it is' if one else 'stay where they are'}"
        return f"everything but {_and(a['except'])} stays" if a.get("except") else "nothing moves"


@register
class Lifted(GoalPredicate):
    name, doc, moves = "lifted", "centre rose by at least dz", ("obj",)
    naming = SkillWords("lift", "lift an object off the table", 9)
    example = "lift"
    args = (Arg("obj", "object"), Arg("dz", "number", low=0, high=0.5, unit="m"))
    measure = staticmethod(geo.lifted)

    def rests(self, a: Args) -> list[tuple[str, RestPlace]]:
        return [(str(a.get("obj")), RestPlace("up", f"lifted(obj={a.get('obj')})"))]
    phrasings = {"": ("lift {obj} by at least {dz:cm}", "raise {obj} at least {dz:cm}",
                      "{obj} should end up at least {dz:cm} higher than it starts")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [Raised(source, a["obj"], a["dz"])]

    def tightened(self, a: Args) -> dict[str, Any]:
        return {**a, "dz": float(a["dz"]) + PLAN_MARGIN / 2}

    def words(self, a: Args) -> str:
        return f"lift {a['obj']} by at least {a['dz'] * 100:g} cm"


@register
class HeightOf(GoalPredicate):
    name, doc, moves = "height_of", "centre height within tol of z", ("obj",)
    naming = SkillWords("lift", "hold an object at a target height", 8)
    example = "stack"
    args = (Arg("obj", "object"), Arg("z", "number", low=-0.001, high=0.6, unit="m"), _tol())
    measure = staticmethod(geo.height_of)
    phrasings = {"": ("hold {obj} with its centre {z:cm} above the table",
                      "{obj} should end with its centre {z:cm} above the table")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [AtHeight(source, a["obj"], a["z"], a["tol"])]

    def words(self, a: Args) -> str:
        return f"hold {a['obj']} with its centre {a['z'] * 100:g} cm above the table"


@register
class OnTableRest(GoalPredicate):
    name, doc, goal = "on_table", "resting on the table", False
    example = "place"
    args = (Arg("obj", "object"), _tol())
    measure = staticmethod(geo.on_table)
    phrasings = {"": ("{obj} rests on the table", "set {obj} down on the table", "{obj} should end up on the table")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [OnTable(source, a["obj"], a["tol"])]

    def qualifies(self, a: Args) -> tuple[str, str]:
        return str(a["obj"]), "on the table"

    def words(self, a: Args) -> str:
        return f"{a['obj']} rests on the table"


@register
class Stack(GoalPredicate):
    name, doc, moves = "stack", "a tower, bottom first, on the table", ("objs",)
    naming = SkillWords("stack", "stack objects into a column, bottom first", 0)
    example = "stack"
    args = (Arg("objs", "objects", min_items=2), _tol())
    measure = staticmethod(geo.stack)
    phrasings = {"": ("stack {objs} into a tower, {objs[0]} at the bottom", "build a tower of {objs}, bottom first",
                      "pile {objs} into a tower with {objs[0]} at the bottom and {objs[-1]} on top")}

    def extra_problems(self, a: Args) -> list[str]:
        return ["check stack: needs at least 2 objects, bottom first"] if len(a["objs"]) < 2 else []

    def rests(self, a: Args) -> list[tuple[str, RestPlace]]:
        said = f"stack(objs=[{', '.join(map(str, a.get('objs') or []))}])"
        return [(str(name), RestPlace("on", said)) for name in list(a.get("objs") or [])[1:]]

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        objs = a["objs"]
        return [OnTable(source, objs[0], a["tol"])] + [RestsOn(source, top, (base,), a["tol"])
                                                       for base, top in zip(objs, objs[1:])]

    def words(self, a: Args) -> str:
        return f"stack {_and(a['objs'])} into a tower, {a['objs'][0]} at the bottom"
