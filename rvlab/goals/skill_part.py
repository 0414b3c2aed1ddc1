"""Split a goal into the part a placement of centres achieves and the part only a skill does (a joint's state,
a yaw, the inside of a drawer or a lidded box), so the solver plans the first and names the second.

Why: a goal with one check the solver cannot place used to get no plan at all ("a cube into the drawer and the
drawer closed" got no sub-goal for the cube). What a `LeftToSkill` check still says about centres is read from
the predicate's declared arguments, never from its name:

- a check over a fixture alone (an `Arg` of kind "fixture", no object): the fixture's joint, the skill's; its
  final state is set after every object goes into that fixture (a container is open while things go in);
- a check over an object and a fixture: the object ends inside the fixture's interior. The interior's place
  comes from the observation's `articulated` table as it will be when the fixture is fully open: a drawer's
  inside slides out with it along the pull (from the inside's centre towards the handle) by the travel left
  (`limits[1] - joint_position`); a lidded box's inside does not move with its lid. Any other kind's inside is
  left to the skill, with a note saying its place depends on the joint in a way the table does not give.
  Several objects into one interior go in a row along its longer side, if they fit;
- a check over an object alone (a yaw, a turn): the object's position is free; it stays where it is unless a
  placement check moves it.

The interior targets become fixed points (x, y) for the search, at the level ("inside", (fixture,)): on the
interior's floor (rvlab.goals.candidates), so what rests on such an object (a stack inside) is placed above it
by the same rule as anywhere else. The checks left to the skill are not judged on the predicted state (it does not model joints
or yaws); every other check is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from rvlab.goals.constraints import Constraint, FixedPoint, LeftToSkill
from rvlab.goals.geometry import half_extents_xy
from rvlab.goals.predicates import REGISTRY

__all__ = ["SkillPart", "open_interior", "opened", "split"]

Obs = Mapping[str, Any]
GAP = 0.01  # m between objects set in a row inside one interior (finger room for the one set down beside)


@dataclass
class SkillPart:
    """The goal's constraints with the skill's part replaced by what it says about centres."""
    constraints: list[Constraint]
    left: list[int]  # checks the skill achieves (not judged on the predicted state)
    notes: list[str]
    inside: dict[str, str] = field(default_factory=dict)  # object -> the fixture (or box) it is set down inside
    free: set[str] = field(default_factory=set)  # objects only the skill's checks name: they stay unless moved
    opened: set[str] = field(default_factory=set)  # fixtures objects go into: open while they do


def _fixture_of(check: Mapping[str, Any], obs: Obs) -> str | None:
    table = obs.get("articulated") or {}
    for arg in REGISTRY[check["check"]].args:
        if arg.kind == "fixture" and check.get(arg.name) in table:
            return str(check[arg.name])
        if arg.kind == "fixture" and check.get(arg.name) == "box" and obs.get("box"):
            return "box"
    return None


def open_interior(obs: Obs, fixture: str) -> tuple[list[float], list[float], float] | None:
    """(floor centre, inner size x/y/depth, yaw) of the fixture's inside when fully open; None when the table
    does not say where that is."""
    if fixture == "box":
        box = obs["box"]
        return [float(v) for v in box["position"]], [float(v) for v in box["size"]], 0.0
    f = obs["articulated"][fixture]
    inner = f["interior"]
    centre = [float(v) for v in inner["center"]]
    size, yaw = [float(v) for v in inner["size"]], float(inner["yaw"])
    if f.get("kind") == "lid_box":
        return centre, size, yaw
    if f.get("kind") == "drawer":
        dx, dy = float(f["handle"][0]) - centre[0], float(f["handle"][1]) - centre[1]
        n = math.hypot(dx, dy)
        travel = float(f["limits"][1]) - float(f["joint_position"])
        if n < 1e-9:
            return None
        return [centre[0] + dx / n * travel, centre[1] + dy / n * travel, centre[2]], size, yaw
    return None


def _row(obs: Obs, objs: list[str], size: list[float], yaw: float) -> list[tuple[float, float]] | None:
    """Local (x, y) offsets from the interior's centre for `objs` set in a row along its longer side, or None
    when they do not fit."""
    along = 0 if size[0] >= size[1] else 1
    halves = [half_extents_xy({**obs["objects"][o], "yaw": -yaw}) for o in objs]
    widths = [2 * h[along] for h in halves]
    total = sum(widths) + GAP * (len(objs) - 1)
    if total > size[along] or any(2 * h[1 - along] > size[1 - along] for h in halves):
        return None
    out, at = [], -total / 2
    for w in widths:
        pos = [0.0, 0.0]
        pos[along] = at + w / 2
        out.append((pos[0], pos[1]))
        at += w + GAP
    return out


def split(checks: list[dict[str, Any]], constraints: list[Constraint], involved: list[list[str]],
          describe: Any, obs: Obs) -> SkillPart:
    skill = [c for c in constraints if isinstance(c, LeftToSkill)]
    left = sorted({c.source for c in skill})
    out = [c for c in constraints if not isinstance(c, LeftToSkill)]
    placed = {o for k, inv in enumerate(involved) if k not in left for o in inv}
    fixtures = {k: _fixture_of(checks[k], obs) for k in left}
    into: dict[str, list[tuple[int, str]]] = {}  # fixture -> (check, object) put into it
    for c in skill:
        f = fixtures[c.source]
        if f is not None and len(c.objs) == 1:
            into.setdefault(f, []).append((c.source, c.objs[0]))
    notes: dict[int, str] = {}
    inside: dict[str, str] = {}
    done: set[int] = set()
    into_open: set[str] = set()
    for f, items in into.items():
        spot = open_interior(obs, f)
        objs = list(dict.fromkeys(o for _, o in items))
        offsets = _row(obs, objs, spot[1], spot[2]) if spot is not None else None
        for k, o in items:
            if spot is None:
                notes[k] = (f"{describe(k)}: where {f}'s inside is depends on its joint in a way the observation "
                            "does not give: left to the skill")
                continue
            if offsets is None:
                notes[k] = f"{describe(k)}: {', '.join(objs)} do not fit side by side in {f}: left to the skill"
                continue
            (cx, cy, floor), (ix, iy, _), yaw = spot
            lx, ly = offsets[objs.index(o)]
            x = cx + math.cos(yaw) * lx - math.sin(yaw) * ly
            y = cy + math.sin(yaw) * lx + math.cos(yaw) * ly
            out.append(FixedPoint(k, o, x, y, None, 0.005))
            inside[o] = f
            if f == "box":  # the open box: the placement is the whole check
                done.add(k)
                continue
            into_open.add(f)
            first = "" if f == "box" else f"open {f} fully first (its inside is reachable only open), then "
            notes[k] = (f"{describe(k)}: {first}set {o} down inside it at ({x:.3f}, {y:.3f}); the rest (its "
                        "joint's final state) is left to the skill")
    for c in skill:
        k = c.source
        if k in notes or k in done:
            continue
        f = fixtures[k]
        if f is not None and not c.objs:
            after = sorted({o for _, o in into.get(f, [])})
            when = f" after {', '.join(after)} go in (it must be open while they do)" if after else ""
            notes[k] = f"{describe(k)}: {c.why}; set it{when}: left to the skill"
        else:
            notes[k] = f"{describe(k)}: {c.why}: left to the skill"
    free = {o for c in skill for o in c.objs if o not in placed and o not in inside}
    left = [k for k in left if k not in done]
    return SkillPart(out, left, [notes[k] for k in left], inside, free, into_open)


def opened(obs: Obs, fixtures: set[str]) -> dict[str, Any]:
    """The observation's `articulated` table with each of `fixtures` fully open (a drawer's inside and handle
    slid out with it): the state the placements leave, before the skill sets the joints' final states."""
    out = {name: dict(f) for name, f in (obs.get("articulated") or {}).items()}
    for name in fixtures:
        f = out[name]
        spot = open_interior(obs, name)
        if spot is None:
            continue
        shift = [a - b for a, b in zip(spot[0], f["interior"]["center"])]
        out[name] = {**f, "joint_position": float(f["limits"][1]), "open_fraction": 1.0,
                     "handle": [round(float(v) + d, 6) for v, d in zip(f["handle"], shift)],
                     "interior": {**f["interior"], "center": [round(v, 6) for v in spot[0]]}}
    return out
