"""Where every moved object must end up, from a task's checks: what each check fixes (a centre, a support, the
box), the spots chosen for goals that fix none (rows, an order, an offset from a neighbour), and the centres
resolved in dependency order (a support's top before what rests on it). Part of `rvlab.agents.decompose`."""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.agents.subgoals import Obs, _r
from rvlab.goals.geometry import on_table
from rvlab.goals.table import FINGER_CLEARANCE, find_layout, free_spot_near, has_something_on_top, object_height


BOX_SPOT_GAP = 0.015
"""Gap between neighbours in the box: 0.13 m inside holds two 5 cm cubes side by side along x with room to spare."""
_COVERED = ("at", "near_xy", "on_top", "stack", "in_box", "on_table", "unchanged")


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
