"""The order of a task's moves: supports before what rests on them, and a free spot to park an object first when
its target is taken by one still to move. Part of `rvlab.agents.decompose`."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.agents.subgoals import Obs, _r
from rvlab.goals.table import free_spots, object_height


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
