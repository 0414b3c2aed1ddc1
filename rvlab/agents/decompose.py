"""Decompose a task into sub-goals that one pick-and-place each achieves, computed from its checks.

Why: a small model fails a composite task on geometry it has to work out itself (both cubes set at the box
centre, so the second lands on the first; a tower whose upper cubes go on the table; a swap that drops a cube
onto the other). The checks already say where every moved object must end up, so the geometry is computed
here, for any task in the check vocabulary, and the planner composes the pieces (Code as Policies' "write each
undefined piece as its own step"): one sub-goal per moved object, in an order in which each target is free and
each support is already in place, each with the centre it must reach and the skill call that achieves it.
Where a learned skill covers a sub-goal (it was verified on a task of the same kind), the call uses it, re-
targeted by matching its defaults against the task it was learned on; otherwise the seed skill
`pick_and_place_cube`. Goals the sub-goals cannot express (lifted, height_of, order without targets) are named
in `notes`, so the planner knows what is left to it.

When a learned skill was verified on a task that moved several objects, one after another, each to its own
target (its keyword parameters are a list of object names and a list of targets, and their defaults are that
task's objects and targets), it can do every sub-goal of a new task of the same kind in one call: `whole_call`.
That is how the library compounds: a square is a line skill called with four targets, not a new loop. The
section ends with the run() keyword parameters that carry this task's values (copy-ready literals), because a
small model copies the defaults of whatever skill it sees first, and those belong to another task.

API: `decompose(checks, observation, skills=()) -> Decomposition` (plain data; `to_dict`, `prompt_text`,
`status(check_results)`: which sub-goals the attempt reached, judged by the checks of each).
"""

from __future__ import annotations

import ast
import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.goals.geometry import on_table, unchanged_objs
from rvlab.agents.layout import (FINGER_CLEARANCE, find_layout, free_spot_near, free_spots, has_something_on_top,
                                 object_height)
from rvlab.agents.prompts import SkillInfo
from rvlab.goals.solver import solve

Obs = Mapping[str, Any]
SEED_PLACE = "pick_and_place_cube"
BOX_SPOT_GAP = 0.015
"""Gap between neighbours in the box: 0.13 m inside holds two 5 cm cubes side by side along x with room to spare."""
_COVERED = ("at", "near_xy", "on_top", "stack", "in_box", "on_table", "unchanged")


@dataclass
class SubGoal:
    index: int
    obj: str
    action: str  # place | stack_on | in_box | out_of_the_way
    target: list[float]  # centre [x, y, z] the object must reach
    support: str | None = None
    text: str = ""
    covered_by: str = SEED_PLACE
    call: str = ""
    checks: list[int] = field(default_factory=list)  # indices of the task's checks that judge this object's move
    seed_call: str = ""  # the same step with the seed skill (what the prompt shows when the steps mix skills)


@dataclass
class Decomposition:
    subgoals: list[SubGoal] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    whole_call: str = ""  # one call of a learned skill that does every sub-goal ("" when none does)
    whole_by: str = ""  # that skill's name

    def to_dict(self) -> dict[str, Any]:
        return {"subgoals": [asdict(s) for s in self.subgoals], "notes": list(self.notes),
                "whole_call": self.whole_call, "whole_by": self.whole_by}

    def status(self, results: Sequence[Any]) -> list[dict[str, Any]]:
        """Per sub-goal whether its checks passed (None: no check judges it, e.g. a parking move)."""
        out = []
        for s in self.subgoals:
            judged = [results[k] for k in s.checks if k < len(results)]
            out.append({"index": s.index, "obj": s.obj, "text": s.text,
                        "reached": all(r.passed for r in judged) if judged else None})
        return out

    def _uniform(self) -> bool:
        # One learned skill for every step keeps the steps a loop over one call; steps that would mix skills
        # with different keywords are shown with the seed skill (a small model copied one learned call's
        # keywords into every step of a mixed list and placed a cube on the table that belonged on top).
        return len({s.covered_by for s in self.subgoals}) == 1

    def shown_skills(self) -> list[str]:
        """The learned skills the prompt's sub-goal calls use, in step order (the planner lists them first)."""
        if self.whole_by:
            return [self.whole_by]
        if not self._uniform():
            return []
        return list(dict.fromkeys(s.covered_by for s in self.subgoals if s.covered_by != SEED_PLACE))

    def parameters(self) -> str:
        """run()'s keyword parameters with this task's values: the one-call skill's arguments, the single
        sub-goal's call arguments, or every object's name and target centre."""
        if self.whole_call:
            return _call_args(self.whole_call)
        if len(self.subgoals) == 1:
            relative = self._relative()
            if relative:
                return ", ".join(f"{k}={json.dumps(v)}" for k, v in relative.items())
            return _call_args(self._single_call())
        names = ", ".join(json.dumps(s.obj) for s in self.subgoals)
        targets = ", ".join(_fmt(s.target) for s in self.subgoals)
        return f"{SEQUENCE_KEYWORDS[0]}=[{names}], {SEQUENCE_KEYWORDS[1]}=[{targets}]"

    def parameter_names(self) -> list[str]:
        """The names of `parameters()` (the planner's example must not contradict them); [] without sub-goals."""
        if not self.subgoals:
            return []
        if self.whole_call:
            return _call_keywords(self.whole_call)
        if len(self.subgoals) == 1:
            return list(self._relative()) or _call_keywords(self._single_call())
        return list(SEQUENCE_KEYWORDS)

    def _relative(self) -> dict[str, str]:
        """For one object set on one other with the seed skill: run()'s parameters are the two names
        (RELATIVE_KEYWORDS), and the target is read from the support at run time (rule 5), not given.

        Why: with the seed call's absolute target_xy/target_z as parameters, the 1.5B model's stack skill became
        a placement at the support's spot of the day. Such a skill is right on that layout only, and `cover`
        cannot re-target it (the spot is no parameter of any later task), so no later task reused it. With the
        two names it works wherever the support is, and `cover` maps them onto a later sub-goal's."""
        s = self.subgoals[0]
        if s.action != "stack_on" or s.support is None or s.covered_by != SEED_PLACE:
            return {}
        return dict(zip(RELATIVE_KEYWORDS, (s.obj, s.support)))

    def _single_call(self) -> str:
        s = self.subgoals[0]
        return s.call if self._uniform() or not s.seed_call else s.seed_call

    def prompt_text(self) -> str:
        """The planner's `Sub-goals` section: numbered steps with their calls, then what is left."""
        if not self.subgoals:
            return ""
        lines = ["## Sub-goals (computed from the checks; do them in this order" +
                 (")" if self.whole_call else ", one call each)")]
        uniform = self._uniform()
        for s in self.subgoals:
            lines.append(f"{s.index}. {s.text}")
            lines.append(f"   {s.call if uniform or not s.seed_call else s.seed_call}")
        if self.whole_call:
            lines.append(f"All of them in one call of the learned skill {self.whole_by} (verified on a task of this "
                         f"kind; it does the sub-goals in this order):")
            lines.append(f"   {self.whole_call}")
        lines += [f"Note: {n}" for n in self.notes]
        parameters = self.parameters()
        if parameters:
            lines.append(f"run() keyword parameters with this task's values (use them as the defaults): {parameters}")
        return "\n".join(lines)


SEQUENCE_KEYWORDS = ("cube_names", "targets")  # run()'s parameters for several sub-goals: each name and its target
RELATIVE_KEYWORDS = ("top_cube", "bottom_cube")  # for one object set on another: the two names


def _call_keywords(call: str) -> list[str]:
    """`skills.call("x", a=1, b=[2])` -> ["a", "b"]; [] for anything that is not such a call."""
    try:
        node = ast.parse(call, mode="eval").body
    except SyntaxError:
        return []
    return [k.arg for k in node.keywords if k.arg] if isinstance(node, ast.Call) else []


def _call_args(call: str) -> str:
    """`skills.call("x", a=1, b=[2])` -> `a=1, b=[2]`; "" for anything that is not such a call."""
    try:
        node = ast.parse(call, mode="eval").body
        if not isinstance(node, ast.Call):
            return ""
        return ", ".join(f"{k.arg}={json.dumps(ast.literal_eval(k.value))}" for k in node.keywords)
    except (SyntaxError, ValueError):
        return ""


def _r(v: float) -> float:
    return round(float(v), 4) + 0.0


def _fmt(values: Sequence[float]) -> str:
    return "[" + ", ".join(f"{_r(v):g}" for v in values) + "]"



def _box_spots(box: Mapping[str, Any], sizes: Sequence[float]) -> list[list[float]]:
    """Distinct floor spots for n objects: one at the centre, two side by side along x (the fingers close
    along y, so neighbours along x leave them room), more in rows of two."""
    bx, by, floor = box["position"]
    n = len(sizes)
    if n == 1:
        return [[bx, by, floor + sizes[0] / 2]]
    width = max(sizes) + BOX_SPOT_GAP
    spots = []
    rows = math.ceil(n / 2)
    for i, h in enumerate(sizes):
        row, col = divmod(i, 2)
        x = bx + (col - 0.5) * width
        y = by + (row - (rows - 1) / 2) * width
        spots.append([x, y, floor + h / 2])
    return spots


def _targets(checks: Sequence[Mapping[str, Any]], obs: Obs
             ) -> tuple[dict[str, dict[str, Any]], list[Mapping[str, Any]]]:
    """Per moved object what the checks fix (xy, z, support(s), box), and the goal checks no sub-goal expresses."""
    want: dict[str, dict[str, Any]] = {}
    notes: list[Mapping[str, Any]] = []
    for c in checks:
        kind = c.get("check")
        if kind == "at":
            want.setdefault(c["obj"], {}).update(xy=list(c["xyz"][:2]), z=float(c["xyz"][2]))
        elif kind == "near_xy":
            want.setdefault(c["obj"], {})["xy"] = list(c["xy"])
        elif kind == "on_top":
            bases = c["b"] if isinstance(c["b"], list) else [c["b"]]
            want.setdefault(c["a"], {})["on"] = bases
        elif kind == "stack":
            objs = c["objs"]
            want.setdefault(objs[0], {}).setdefault("table", True)
            for lower, upper in zip(objs, objs[1:]):
                want.setdefault(upper, {})["on"] = [lower]
        elif kind == "in_box":
            want.setdefault(c["obj"], {})["box"] = True
        elif kind not in _COVERED:
            notes.append(c)  # worded in decompose(), once the targets are known
    return want, notes


CHOSEN_MARGIN = 0.01
"""How far past an `order` check's minimum gap a chosen spot goes, so the robot's millimetres do not decide it."""


def _chosen_row_targets(checks: Sequence[Mapping[str, Any]], want: dict[str, dict[str, Any]], obs: Obs,
                        kept: set[str]) -> None:
    """Spots for goals that fix none, chosen here rather than left to the skill: the 1.5B model, given no
    target, wrote run(robot, cube_names=[], targets=[]) and moved nothing, or put the wrong object on top.

    - A row: every object of a `spacing` list along an axis has no other target and is not kept; the row
      goes, in list order (or the order an `order` check on that axis gives), at free table spots nearest the
      workspace middle (`layout.find_layout`; clear of where the row's objects stand when it fits, else over
      them, and `_order` moves them in turn). Only when the spacing leaves the open fingers room.
    - Further along x or y (`_chosen_order_targets`): a two-object `order` whose one object moves, in no row,
      and whose other is kept; the mover goes to the free spot nearest where it is that is past the other by
      the gap.
    - Higher: a two-object `order` on z whose upper object moves and whose lower one is kept; the upper one
      rests on the lower one when that clears the gap.
    Anything else stays the skill's to choose, as before."""
    objects = obs.get("objects") or {}

    def open_(name: str) -> bool:
        return name in objects and name not in want and name not in kept

    for c in checks:
        if c.get("check") != "spacing" or c.get("axis") not in ("x", "y"):
            continue
        objs, axis, d = list(c["objs"]), str(c["axis"]), float(c["d"])
        if len(set(objs)) != len(objs) or not all(open_(o) for o in objs):
            continue
        half = max(_half_width(obs, o) for o in objs)
        if d < 2 * half + FINGER_CLEARANCE[ck.AXES[axis]]:
            continue  # too tight for the fingers: left to the skill
        sign = 1.0
        for o in checks:
            if o.get("check") == "order" and o.get("axis") == axis and set(objs) <= set(o["objs"]):
                ranks = [list(o["objs"]).index(n) for n in objs]
                sign = 1.0 if ranks == sorted(ranks) else -1.0 if ranks == sorted(ranks, reverse=True) else 0.0
                if float(o.get("min_gap", 0.0)) > d:
                    sign = 0.0
        if not sign:
            continue
        offsets = [(sign * i * d, 0.0) for i in range(len(objs))]
        # clear of where the row's own objects stand if it fits; else over them (`_order` moves them first)
        placed = find_layout(obs, offsets, axes=(axis,), half=half) or \
            find_layout(obs, offsets, axes=(axis,), half=half, exclude=objs)
        if placed:
            for name, xy in zip(objs, placed[0]):
                want[name] = {"xy": [_r(xy[0]), _r(xy[1])]}


def _chosen_order_targets(checks: Sequence[Mapping[str, Any]], want: dict[str, dict[str, Any]], obs: Obs,
                          kept: set[str]) -> None:
    """The `order` half of `_chosen_row_targets`, run after `_offset_targets` (a spot that a spacing fixes wins)."""
    objects = obs.get("objects") or {}
    in_rows = {o for c in checks if c.get("check") in ("aligned", "spacing") for o in c["objs"]}

    def open_(name: str) -> bool:
        return name in objects and name not in want and name not in kept and name not in in_rows

    for c in checks:
        if c.get("check") != "order" or len(c.get("objs", [])) != 2:
            continue
        (low, high), axis, gap = c["objs"], str(c["axis"]), float(c.get("min_gap", 0.0))
        mover, other = (high, low) if open_(high) and low in kept else (low, high) if open_(low) and \
            high in kept else (None, None)
        if mover is None:
            continue
        ref = [float(v) for v in objects[other]["position"]]
        if axis == "z":
            if mover == high and (object_height(obs, low) + object_height(obs, high)) / 2 >= gap + CHOSEN_MARGIN \
                    and not has_something_on_top(obs, low):
                want[mover] = {"on": [low]}
            continue
        i = ck.AXES[axis]
        past = ref[i] + (gap + CHOSEN_MARGIN if mover == high else -gap - CHOSEN_MARGIN)
        here = [float(v) for v in objects[mover]["position"][:2]]
        pref = (past if i == 0 else here[0], past if i == 1 else here[1])
        beyond = (lambda x, y: (x, y)[i] >= past) if mover == high else (lambda x, y: (x, y)[i] <= past)
        spot = free_spot_near(obs, pref, beyond, half=_half_width(obs, mover))
        if spot:
            want[mover] = {"xy": [_r(spot[0]), _r(spot[1])]}


def _half_width(obs: Obs, name: str) -> float:
    """Half an object's larger footprint side as it will be set down (square to the axes, yaw 0)."""
    return max(float(v) for v in (obs.get("objects") or {})[name]["size"][:2]) / 2


def _offset_targets(checks: Sequence[Mapping[str, Any]], want: dict[str, dict[str, Any]], obs: Obs,
                    kept: set[str]) -> None:
    """Targets fixed only by distance from a neighbour ("8 cm in front of X, in line with it"): an object no
    check gives a spot, whose distance from its neighbour in a `spacing` list is given along an axis, whose side
    an `order` check on that axis gives and whose other coordinate an `aligned` check on it ties to the
    neighbour's, goes to the neighbour's centre offset by that distance (the neighbour's final centre when it
    moves too, so a row is continued step by step). Anything less is left to the skill, as before."""
    objects = obs.get("objects") or {}

    def together(kind: str, axis: str, a: str, b: str) -> list[str] | None:
        return next((list(c["objs"]) for c in checks if c.get("check") == kind and c.get("axis") == axis
                     and a in c.get("objs", []) and b in c.get("objs", [])), None)

    for c in checks:
        if c.get("check") != "spacing" or not c.get("axis"):
            continue
        objs, axis = list(c["objs"]), str(c["axis"])
        for i, name in enumerate(objs):
            if name in want or name in kept or name not in objects:
                continue
            for j in (i - 1, i + 1):
                if not 0 <= j < len(objs) or objs[j] == name:
                    continue
                ordered = together("order", axis, name, objs[j])
                if ordered is None or together("aligned", axis, name, objs[j]) is None:
                    continue
                side = 1.0 if ordered.index(name) > ordered.index(objs[j]) else -1.0
                want[name] = {"from": (objs[j], axis, side * float(c["d"]))}
                break


def _resolve(want: dict[str, dict[str, Any]], obs: Obs) -> tuple[dict[str, list[float]], dict[str, str], list[str]]:
    """Final centres, the action of each object, and what could not be resolved."""
    objects = obs.get("objects") or {}
    final: dict[str, list[float]] = {}
    action: dict[str, str] = {}
    notes: list[str] = []
    boxed = [o for o, w in want.items() if w.get("box")]
    box = obs.get("box")
    if boxed and box:
        for obj, spot in zip(boxed, _box_spots(box, [object_height(obs, o) for o in boxed])):
            final[obj], action[obj] = spot, "in_box"

    def centre(name: str, depth: int = 0) -> list[float] | None:
        if name in final:
            return final[name]
        w = want.get(name)
        if w is None:  # not moved: it stays where it is
            return [float(v) for v in objects[name]["position"]] if name in objects else None
        if depth > len(want) + 1:
            return None
        if "on" in w:
            bases = [centre(b, depth + 1) for b in w["on"]]
            if any(b is None for b in bases):
                return None
            top = max(b[2] + object_height(obs, n) / 2 for b, n in zip(bases, w["on"]))  # type: ignore[index]
            xy = w.get("xy") or [sum(b[0] for b in bases) / len(bases), sum(b[1] for b in bases) / len(bases)]  # type: ignore[index]
            final[name], action[name] = [xy[0], xy[1], top + object_height(obs, name) / 2], "stack_on"
        elif "xy" in w:
            z = w.get("z", object_height(obs, name) / 2)
            final[name], action[name] = [w["xy"][0], w["xy"][1], z], "place"
        elif "from" in w:
            ref, axis, d = w["from"]
            base = centre(ref, depth + 1)
            if base is None:
                return None
            xy = [base[0], base[1]]
            xy[ck.AXES[axis]] += d
            final[name], action[name] = [xy[0], xy[1], object_height(obs, name) / 2], "place"
        elif set(w) == {"table"} and _on_table_now(obs, name):
            # A column's bottom that no check gives a spot ("a tower on X where it stands") stays put: the
            # column is built on it, and it is no sub-goal.
            return [float(v) for v in objects[name]["position"]]
        else:
            return None
        return final[name]

    for name in want:
        if name not in objects:
            continue
        if centre(name) is None:
            notes.append(f"no target for {name} follows from the checks: the skill must choose one")
    return {k: [_r(v) for v in p] for k, p in final.items()}, action, notes


def _on_table_now(obs: Obs, name: str) -> bool:
    """Does `name` rest on the table now (the on_table predicate, at a check's default tolerance)?"""
    return on_table({"obj": name, "tol": ck.DEFAULT_TOL}, obs, obs)[0]


def _occupies(obs: Obs, name: str, where: Sequence[float], target: Sequence[float], other: str) -> bool:
    """Does `other`, at `where`, sit in the footprint of `name`'s target?"""
    objects = obs.get("objects") or {}
    (ax, ay), (bx, by) = ck.half_extents_xy(objects[name]), ck.half_extents_xy(objects[other])
    dz = abs(where[2] - target[2])
    return abs(where[0] - target[0]) < ax + bx and abs(where[1] - target[1]) < ay + by and \
        dz < (object_height(obs, name) + object_height(obs, other)) / 2


def _order(final: dict[str, list[float]], action: dict[str, str], want: dict[str, dict[str, Any]], obs: Obs,
           ) -> tuple[list[tuple[str, list[float], str]], list[str]]:
    """Supports before what rests on them; an object whose target is occupied by one still to move goes after
    it; a cycle (a swap) is broken by moving one object out of the way to a free spot first."""
    objects = obs.get("objects") or {}
    pending = [o for o in want if o in final]
    where = {n: [float(v) for v in o["position"]] for n, o in objects.items()}
    steps: list[tuple[str, list[float], str]] = []
    notes: list[str] = []
    parked: set[str] = set()
    while pending:
        ready = []
        for obj in pending:
            supports = want[obj].get("on", [])
            if any(s in pending for s in supports):
                continue
            if any(other != obj and other in pending and _occupies(obs, obj, where[other], final[obj], other)
                   for other in objects):
                continue
            ready.append(obj)
        if not ready:
            blocked = next((o for o in pending if o not in parked), pending[0])
            spot = _free_spot(obs, where, final)
            if spot is None or blocked in parked:
                notes.append("the targets block each other and no free spot was found: order the moves yourself")
                ready = [pending[0]]
            else:
                parked.add(blocked)
                spot3 = [spot[0], spot[1], _r(object_height(obs, blocked) / 2)]
                steps.append((blocked, spot3, "out_of_the_way"))
                where[blocked] = spot3
                continue
        obj = ready[0]
        steps.append((obj, final[obj], action[obj]))
        where[obj] = final[obj]
        pending.remove(obj)
    return steps, notes


def _free_spot(obs: Obs, where: Mapping[str, Sequence[float]], final: Mapping[str, Sequence[float]]) -> list[float] | None:
    moved = {**{n: {"position": list(p), "size": (obs.get("objects") or {})[n]["size"]} for n, p in where.items()}}
    for n, p in final.items():
        moved[f"__target_{n}"] = {"position": list(p), "size": (obs.get("objects") or {})[n]["size"]}
    spots = free_spots({**obs, "objects": moved}, n=1)
    return [_r(spots[0][0]), _r(spots[0][1])] if spots else None


# ------------------------------------------------------------------------------------------ coverage

def _learned_task(skill: Any) -> Mapping[str, Any] | None:
    prov = getattr(skill, "provenance", None)
    extra = getattr(prov, "extra", None) or {}
    task = extra.get("learned_task") if isinstance(extra, Mapping) else None
    return task if isinstance(task, Mapping) else None


def _params(skill: Any) -> dict[str, Any]:
    return dict(SkillInfo.from_any(skill).params)


def is_position(value: Any, bools: bool = False) -> bool:
    """An [x, y] or [x, y, z] list of numbers (a skill's default place: a call must re-target it). True and False
    count as numbers only with `bools`, which keeps `sequence_params`' targets test as it always was (the robot
    API refuses them as coordinates)."""
    return isinstance(value, list) and len(value) in (2, 3) and all(
        isinstance(v, (int, float)) and (bools or not isinstance(v, bool)) for v in value)


def _close(a: Any, b: Sequence[float]) -> bool:
    return isinstance(a, list) and len(a) >= 2 and all(isinstance(v, (int, float)) for v in a) and \
        all(abs(float(x) - float(y)) < 1e-3 for x, y in zip(a, b))


def cover(step_action: str, obj: str, target: Sequence[float], support: str | None, skill: Any,
          alone_in_box: bool) -> str | None:
    """A `skills.call(...)` of a learned skill re-targeted to this sub-goal, or None when it does not cover it.

    A skill covers a sub-goal when it was learned on a task that moved one object in the same way, and every
    default that names that task's object, support or target maps onto this sub-goal's."""
    task = _learned_task(skill)
    if task is None:
        return None
    checks = [c for c in task.get("checks") or [] if ck.PREDICATES.get(str(c.get("check"))) is not None]
    moved = ck.moved_objects(checks)
    if len(moved) != 1:
        return None
    kinds = {str(c.get("check")) for c in checks if ck.PREDICATES[str(c["check"])].goal}
    learned_obj = moved[0]
    learned_support = next((c["b"] for c in checks if c.get("check") == "on_top" and isinstance(c.get("b"), str)), None)
    learned_xy = next((list(c.get("xy") or c.get("xyz"))[:2] for c in checks if c.get("check") in ("near_xy", "at")), None)
    wanted = {"stack_on": {"on_top"}, "place": {"near_xy", "at"}, "in_box": {"in_box"}}.get(step_action)
    if wanted is None or not kinds or not kinds <= wanted:
        return None
    args: dict[str, Any] = {}
    targeted = False
    for name, default in _params(skill).items():
        if default == learned_obj:
            args[name] = obj
        elif learned_support is not None and default == learned_support:
            if support is None:
                return None
            args[name] = support
        elif learned_xy is not None and _close(default, learned_xy):
            args[name] = [_r(target[0]), _r(target[1])] + ([_r(target[2])] if len(default) > 2 else [])
            targeted = True
    if obj not in args.values():
        return None
    if any(is_position(default) and name not in args for name, default in _params(skill).items()):
        return None  # a position of the learned task that this sub-goal cannot re-target (a support's old spot)
    if step_action == "place" and not targeted:
        return None
    if step_action == "in_box" and not alone_in_box:
        return None  # it puts the object at the box centre: with others in the box they need distinct spots
    name = SkillInfo.from_any(skill).name
    body = ", ".join(f"{k}={json.dumps(v)}" for k, v in args.items())
    return f'skills.call("{name}", {body})'


def sequence_lists(params: Mapping[str, Any], min_len: int = 1, bools: bool = False
                   ) -> tuple[tuple[str, list[str]], tuple[str, list[Any]]] | None:
    """((names keyword, its default), (targets keyword, its default)) when run()'s defaults hold exactly one list
    of object names and exactly one list of targets (each `is_position`), both at least `min_len` long; their
    lengths may differ (`sequence_params` wants them equal, `pairing_problems` refuses them when they are not)."""
    names = [(k, v) for k, v in params.items()
             if isinstance(v, list) and len(v) >= min_len and all(isinstance(n, str) for n in v)]
    targets = [(k, v) for k, v in params.items()
               if isinstance(v, list) and len(v) >= min_len and all(is_position(t, bools) for t in v)]
    if len(names) != 1 or len(targets) != 1:
        return None
    return names[0], targets[0]


def sequence_params(skill: Any) -> tuple[str, str, list[str], list[list[float]]] | None:
    """(names keyword, targets keyword, their defaults) when run() takes a list of object names and a list of
    targets of the same length, each target an [x, y] or [x, y, z] of numbers."""
    found = sequence_lists(_params(skill), min_len=2, bools=True)
    if found is None or len(found[0][1]) != len(found[1][1]):
        return None
    (names_kw, names), (targets_kw, targets) = found
    return names_kw, targets_kw, list(names), [list(t) for t in targets]


def cover_all(steps: Sequence[tuple[str, Sequence[float], str]], obs: Obs, skill: Any) -> str | None:
    """One `skills.call(...)` of a learned skill that does every step, or None.

    It does when it was learned on a task that moved several objects, its parameters are the names and the
    targets (`sequence_params`), its defaults are that task's objects with their checked targets (so the skill
    moved each name to the target beside it), and each step's target is one the skill's targets can say: an
    [x, y] default sets an object on the table, an [x, y, z] one sets its centre, so a skill that only ever took
    [x, y] cannot put a cube on another."""
    task = _learned_task(skill)
    seq = sequence_params(skill)
    if task is None or seq is None or len(steps) < 2:
        return None
    if len({obj for obj, _, _ in steps}) != len(steps):
        return None  # an object moved twice (parked first): the skill was verified moving each object once,
        # and its own check judges every name at the target beside it, so a parked object fails it
    names_kw, targets_kw, names, targets = seq
    checks = [c for c in task.get("checks") or [] if ck.PREDICATES.get(str(c.get("check"))) is not None]
    moved = set(ck.moved_objects(checks))
    if not set(names) <= moved or len(set(names)) != len(names):
        return None
    checked_xy = {str(c["obj"]): list(c.get("xy") or c.get("xyz"))[:2] for c in checks
                  if c.get("check") in ("near_xy", "at") and isinstance(c.get("obj"), str)}
    matched = [n for n in names if n in checked_xy]
    if not matched or any(not _close(targets[names.index(n)], checked_xy[n]) for n in matched):
        return None
    dims = {len(t) for t in targets}
    objects = obs.get("objects") or {}
    out: list[list[float]] = []
    for obj, target, act in steps:
        if obj not in objects:
            return None
        on_table = act in ("place", "out_of_the_way") and abs(float(target[2]) - object_height(obs, obj) / 2) < 1e-3
        if dims == {2} and not on_table:
            return None
        flat = dims == {2} or (dims == {2, 3} and on_table)
        out.append([_r(target[0]), _r(target[1])] + ([] if flat else [_r(target[2])]))
    name = SkillInfo.from_any(skill).name
    return (f'skills.call("{name}", {names_kw}={json.dumps([s[0] for s in steps])}, '
            f"{targets_kw}={json.dumps(out)})")


def _seed_call(obj: str, target: Sequence[float]) -> str:
    return (f'skills.call("{SEED_PLACE}", cube_name="{obj}", target_xy={_fmt(target[:2])}, '
            f"target_z={_r(target[2]):g})")


def _text(obj: str, action: str, target: Sequence[float], bases: Sequence[str]) -> str:
    where = _fmt(target)
    if action == "stack_on":
        return f"{obj}: onto {' and '.join(bases)}, centre {where}"
    if action == "in_box":
        return f"{obj}: into the box at its own spot, centre {where}"
    if action == "out_of_the_way":
        return f"{obj}: out of the way first, to the free spot {where} (its target is taken)"
    return f"{obj}: on the table at {_fmt(target[:2])}, centre {where}"


def decompose(checks: Sequence[Mapping[str, Any]], observation: Obs, skills: Iterable[Any] = (),
              solver_fallback: bool = True) -> Decomposition:
    """Sub-goals for a task's (normalised) checks in this scene; empty when the checks fix no target and the goal
    solver finds none either. `solver_fallback=False`: the rules alone, as before the solver (the recorded
    sessions' prompts were made with them; tests/test_goals_decompose.py shows the two agree on every recorded
    task)."""
    objects = observation.get("objects") or {}
    valid = [c for c in checks if str(c.get("check")) in ck.PREDICATES]
    if not valid or any(o not in objects for o in ck.moved_objects(valid)):
        return Decomposition()
    want, uncovered = _targets(valid, observation)
    kept = {o for c in valid if c.get("check") == "unchanged" for o in unchanged_objs(c, observation)}
    _chosen_row_targets(valid, want, observation, kept)
    _offset_targets(valid, want, observation, kept)
    _chosen_order_targets(valid, want, observation, kept)
    final, action, notes = _resolve(want, observation)
    moved = set(ck.moved_objects(valid)) - kept
    for c in uncovered:  # a row or an order is implied when every object in it has a target or stays put
        objs = c.get("objs") or [c.get("obj")]
        if not (c.get("check") in ("aligned", "spacing", "order") and
                all(o in final or (o not in want and o not in moved) for o in objs)):
            notes.insert(0, f"{c['check']}({', '.join(f'{k}={v}' for k, v in c.items() if k != 'check')}) is not a "
                         "sub-goal: make sure the skill achieves it")
    if not final:
        solved = _solved_steps(valid, observation) if solver_fallback else None
        if solved is None:
            return Decomposition(notes=notes)
        return _subgoals(*solved, valid, observation, skills, [])  # the solver's sub-goals achieve what was noted
    steps, order_notes = _order(final, action, want, observation)
    notes += order_notes
    bases_of = {o: list(w.get("on") or []) for o, w in want.items()}
    return _subgoals(steps, bases_of, valid, observation, skills, notes)


def _solved_steps(valid: Sequence[Mapping[str, Any]], observation: Obs
                  ) -> tuple[list[tuple[str, list[float], str]], dict[str, list[str]]] | None:
    """The goal solver's moves (rvlab.goals.solver) as steps, for goals the rules above give no sub-goal at all;
    None when it has none either (impossible, or left to the skill)."""
    solution = solve(valid, observation)
    if solution.status != "solved" or not solution.moves:
        return None
    steps = [(m.obj, list(m.target), {"park": "out_of_the_way"}.get(m.kind, m.kind)) for m in solution.moves]
    return steps, {m.obj: list(m.supports) for m in solution.moves if m.kind == "stack_on"}


def _subgoals(steps: Sequence[tuple[str, Sequence[float], str]], bases_of: Mapping[str, list[str]],
              valid: Sequence[Mapping[str, Any]], observation: Obs, skills: Iterable[Any],
              notes: list[str]) -> Decomposition:
    """One sub-goal per step, each with its call (a learned skill that covers it, else the seed skill), and the
    one call of a learned sequence skill that does them all, when one does."""
    skills = list(skills)
    boxed = sum(1 for _, _, a in steps if a == "in_box")
    out = Decomposition(notes=notes)
    for i, (obj, target, act) in enumerate(steps, 1):
        bases = list(bases_of.get(obj) or []) if act == "stack_on" else []
        support = bases[0] if act == "stack_on" and len(bases) == 1 else None
        # rests across several: only the seed call expresses that
        call, by = _seed_call(obj, target), SEED_PLACE
        for skill in skills:
            learned = cover(act, obj, target, support, skill, boxed == 1)
            if learned:
                call, by = learned, SkillInfo.from_any(skill).name
                break
        judged = [] if act == "out_of_the_way" else [k for k, c in enumerate(valid) if obj in ck.moved_objects([c])]
        out.subgoals.append(SubGoal(i, obj, act, list(target), support, _text(obj, act, target, bases), by, call,
                                    judged, _seed_call(obj, target)))
    for skill in skills:
        whole = cover_all(steps, observation, skill)
        if whole:
            out.whole_call, out.whole_by = whole, SkillInfo.from_any(skill).name
            break
    return out
