"""Selectors: an object named by a property of the scene at the start of a task ("the cylinder nearest to cube_red",
"the rightmost cylinder", "the one on top", "the ones in the box"), resolved to scene names before a goal is
validated, so nothing downstream ever sees a description where a name belongs.

Why: a small model wrote a referring phrase verbatim as an object name (issue 29), and a phrase
rule took the box for the cube. Here the reference is data a model or a rule writes, and rvlab measures the
start observation to pick the object; a selector that picks nothing, or cannot decide between two, is one
line naming it, never a guess.

Form (inside a check's object argument, or alone in a list argument):
    {"select": "nearest" | "furthest", "to": NAME | "robot" | "box", "kind"?: ..., "color"?: ...}
    {"select": "leftmost" | "rightmost" | "top", "kind"?: ..., "color"?: ...}        one object
    {"select": "all" | "in_box", "kind"?: ..., "color"?: ...}                         a list of objects
`kind`: "cube", "cylinder" or "object" (any); `color`: a colour the scene's objects have. Left is +y (the
robot's view from the origin, looking along +x). A selector never picks the object it is measured from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from rvlab.goals.geometry import half_extents_xy
from rvlab.textsafe import echo

__all__ = ["KINDS", "ONE", "MANY", "NoMatch", "Resolved", "SelectorError", "is_selector", "resolve", "resolve_checks", "words"]

Obs = Mapping[str, Any]
ONE = ("nearest", "furthest", "leftmost", "rightmost", "top")
MANY = ("all", "in_box")
MEASURED = ("nearest", "furthest")
"""The selectors measured from something (`to`, required); no other takes one."""
KINDS = {"cube": "box", "cylinder": "cylinder", "object": None}
"""A selector's kind -> the observation's shape (None: any)."""
TIE = 0.005
"""Two measures closer than this (metres) are a tie: the selector cannot tell the objects apart."""
_KEYS = {"select", "to", "kind", "color"}


class SelectorError(ValueError):
    """A selector that is malformed, matches nothing or cannot decide (one line naming it). `field` is the
    selector's field at fault ('select', 'to', 'kind', 'color' or the unknown one), so a caller or a test
    reads which part was wrong from data rather than from the sentence."""

    def __init__(self, message: str, field: str = "select") -> None:
        super().__init__(message)
        self.field = field


class NoMatch(SelectorError):
    """A well-formed selector that this layout answers with no object or with a tie (another layout may not).
    `tied`: the objects it cannot tell apart (empty when nothing matches)."""

    def __init__(self, message: str, tied: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.tied = tied


def is_selector(value: Any) -> bool:
    return isinstance(value, Mapping) and "select" in value


def words(sel: Mapping[str, Any]) -> str:
    """'the cube nearest to box': a selector as a person says it (errors and read-backs name it so)."""
    what = " ".join(str(w) for w in (sel.get("color"), sel.get("kind") or "object") if w)
    how = sel.get("select")
    if how in ("nearest", "furthest"):
        return f"the {what} {how} {'to' if how == 'nearest' else 'from'} {sel.get('to')}"
    if how == "top":
        return f"the {what} on top"
    if how == "all":
        return f"every {what}"
    if how == "in_box":
        return f"every {what} in the box"
    return f"the {how} {what}"


def _point(obs: Obs, name: str) -> tuple[float, float]:
    if name == "robot":
        return 0.0, 0.0
    if name == "box":
        if not obs.get("box"):
            raise SelectorError("the scene has no box", "to")
        p = obs["box"]["position"]
    else:
        objects = obs.get("objects") or {}
        if name not in objects:
            raise SelectorError(f"unknown object {echo(name)} to measure from; objects are {', '.join(objects)}", "to")
        p = objects[name]["position"]
    return float(p[0]), float(p[1])


def _candidates(sel: Mapping[str, Any], obs: Obs) -> list[str]:
    unknown = set(sel) - _KEYS
    if unknown:
        field = sorted(unknown)[0]
        raise SelectorError(f"unknown selector field {echo(field)}; fields are {', '.join(sorted(_KEYS))}", str(field))
    kind = sel.get("kind") or "object"
    if kind not in KINDS:
        raise SelectorError(f"selector kind {echo(kind)}; allowed: {', '.join(KINDS)}", "kind")
    objects = obs.get("objects") or {}
    colors = {str(o.get("color", "")).lower() for o in objects.values()}
    color = sel.get("color")
    if color is not None and str(color).lower() not in colors:
        raise SelectorError(f"selector color {echo(color)}; colours here are {', '.join(sorted(colors))}", "color")
    shape = KINDS[kind]
    return [n for n, o in objects.items() if (shape is None or o.get("shape", "box") == shape)
            and (color is None or str(o.get("color", "")).lower() == str(color).lower()) and n != sel.get("to")]


def _inside_box(o: Mapping[str, Any], box: Mapping[str, Any]) -> bool:
    (bx, by, _), (ix, iy, _) = box["position"], box["size"]
    hx, hy = half_extents_xy(o)
    x, y = o["position"][:2]
    return abs(x - bx) + hx <= ix / 2 + 0.01 and abs(y - by) + hy <= iy / 2 + 0.01


def _on_something(name: str, objects: Mapping[str, Any]) -> bool:
    o = objects[name]
    bottom = o["position"][2] - o["size"][2] / 2
    return bottom > 0.01 and any(
        n != name and abs(p["position"][2] + p["size"][2] / 2 - bottom) < 0.01
        and abs(p["position"][0] - o["position"][0]) < 0.05 and abs(p["position"][1] - o["position"][1]) < 0.05
        for n, p in objects.items())


def resolve(sel: Mapping[str, Any], obs: Obs) -> str | list[str]:
    """The object (ONE selectors) or objects (MANY, scene order) `sel` names in `obs`; SelectorError else."""
    how = sel.get("select")
    if how not in ONE + MANY:
        raise SelectorError(f"selector {echo(how)}; allowed: {', '.join(ONE + MANY)}")
    if how in MEASURED and not isinstance(sel.get("to"), str):
        raise SelectorError(f"selector {how} needs 'to': an object, 'box' or 'robot'", "to")
    if how not in MEASURED and "to" in sel:
        raise SelectorError(f"selector {how} takes no 'to'", "to")
    found = _candidates(sel, obs)
    objects = obs.get("objects") or {}
    if how == "all":
        chosen = found
    elif how == "in_box":
        chosen = [n for n in found if obs.get("box") and _inside_box(objects[n], obs["box"])]
    else:
        if how == "top":
            found = [n for n in found if _on_something(n, objects)]
        if not found:
            raise NoMatch(f"{words(sel)} matches nothing in this scene")
        if how in ("nearest", "furthest"):
            tx, ty = _point(obs, sel["to"])
            key = {n: math.hypot(objects[n]["position"][0] - tx, objects[n]["position"][1] - ty) for n in found}
        elif how == "top":
            key = {n: objects[n]["position"][2] for n in found}
        else:
            key = {n: objects[n]["position"][1] for n in found}
        best = (min if how in ("nearest", "rightmost") else max)(key.values())
        chosen = [n for n in found if abs(key[n] - best) < TIE]
        if len(chosen) > 1:
            raise NoMatch(f"{words(sel)} matches {len(chosen)} objects equally ({', '.join(chosen)})", tuple(chosen))
        return chosen[0]
    if not chosen:
        raise NoMatch(f"{words(sel)} matches nothing in this scene")
    return chosen


@dataclass(frozen=True)
class Resolved:
    """One selector resolved: where it stood (`checks[i].arg`), what it said, what it named."""
    where: str
    selector: dict[str, Any]
    names: str | list[str]

    def line(self) -> str:
        return f"{self.where}: {words(self.selector)} = {self.names if isinstance(self.names, str) else ', '.join(self.names)}"


def resolve_checks(checks: list[Any], obs: Obs, layout_known: bool = True
                   ) -> tuple[list[Any], list[Resolved], list[str]]:
    """Every selector in the checks' values replaced by the names it picks in `obs` (a list argument may hold
    MANY selectors, spliced in, and ONE selectors as items). Returns (checks, what was resolved, problems);
    a check without selectors is returned as it was (the same object). `layout_known` False: `obs` is only
    one layout of the scene, so a selector it answers with nothing or a tie is no problem (the check is then
    left out of the checks returned: nothing can be validated of it before its layout is known)."""
    out, done, problems = [], [], []
    for i, check in enumerate(checks):
        if not isinstance(check, Mapping) or not any(_has_selector(v) for v in check.values()):
            out.append(check)
            continue
        new, open_ = dict(check), False
        for key, value in check.items():
            where = f"checks[{i}].{key}"
            try:
                new[key] = _resolve_value(value, obs, where, done)
            except NoMatch as exc:
                if layout_known:
                    problems.append(f"{where}: {exc}")
                open_ = True
            except SelectorError as exc:
                problems.append(f"{where}: {exc}")
        if not (open_ and not layout_known):
            out.append(new)
    return out, done, problems


def _has_selector(value: Any) -> bool:
    return is_selector(value) or (isinstance(value, list) and any(is_selector(v) for v in value))


def _resolve_value(value: Any, obs: Obs, where: str, done: list[Resolved]) -> Any:
    if is_selector(value):
        names = resolve(value, obs)
        done.append(Resolved(where, dict(value), names))
        return names
    if isinstance(value, list) and any(is_selector(v) for v in value):
        items: list[Any] = []
        for v in value:
            if is_selector(v):
                names = resolve(v, obs)
                done.append(Resolved(where, dict(v), names))
                items += names if isinstance(names, list) else [names]
            else:
                items.append(v)
        return items
    return value
