"""The order of the moves that take every object to its target, with a parking spot when targets block.

Why separate from the search: where objects end up and in which order they get there are different questions.
A move can go when its supports are already at their targets and its target is free: no object that still has
to move stands there (within the fingers' clearance, at that height), and nothing that still has to move stands
on it. When no move can go (two objects trade places, or a ring of them), one of them is set down first at a
free table spot clear of every object and every target (nearest the workspace middle), and moved on later.
An object the search set aside (`Placement.aside`: no check names it, it stood where a target goes) has a
parking move as its last: that spot is where it ends.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from rvlab.goals.candidates import Rules, _clear, _points
from rvlab.goals.state import Placement, footprint
from rvlab.goals.table import BOX_WALL

__all__ = ["Move", "order_moves"]


@dataclass
class Move:
    obj: str
    target: list[float]  # the centre it is set down at
    kind: str  # place | stack_on | in_box | park
    supports: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        return {"obj": self.obj, "target": list(self.target), "kind": self.kind, "supports": list(self.supports)}


def _half(obs: Mapping[str, Any], name: str, turned: set[str]) -> tuple[float, float]:
    """Half extents of `name`'s footprint: square to the axes once a move has set it down (yaw 0)."""
    o = obs["objects"][name]
    return (o["size"][0] / 2, o["size"][1] / 2) if name in turned else footprint(o)


def _blocks(obs: Mapping[str, Any], mover: str, target: list[float], other: str, where: list[float],
            turned: set[str]) -> bool:
    """Does `other`, standing at `where`, sit in the way of setting `mover` down at `target`: would the two
    bodies intersect? Only that: a neighbour within the fingers' clearance of a target is a spot the checks or
    the candidates already vetted, and holding a move back for it reorders steps for nothing."""
    a, b = obs["objects"][mover], obs["objects"][other]
    (ax, ay), (bx, by) = (a["size"][0] / 2, a["size"][1] / 2), _half(obs, other, turned)
    dz = abs(where[2] - target[2])
    return abs(where[0] - target[0]) < ax + bx - 1e-9 and abs(where[1] - target[1]) < ay + by - 1e-9 and \
        dz < (a["size"][2] + b["size"][2]) / 2


def _on(obs: Mapping[str, Any], top: str, top_at: list[float], base: str, base_at: list[float],
        turned: set[str]) -> bool:
    b = obs["objects"][base]
    (tx, ty), (bx, by) = _half(obs, top, turned), _half(obs, base, turned)
    return top_at[2] > base_at[2] + b["size"][2] / 4 and abs(top_at[0] - base_at[0]) < tx + bx and \
        abs(top_at[1] - base_at[1]) < ty + by


PARK_NEAR = (0.5, 0.0)
"""Where a parking spot is looked for first: the workspace middle, where the arm reaches best and the next move
starts from (rvlab.goals.table.free_spots' preference too)."""


def _parking(obs: Mapping[str, Any], obj: str, where: Mapping[str, list[float]],
             targets: Mapping[str, list[float]], turned: set[str]) -> list[float] | None:
    rows = [(p[0], p[1], *_half(obs, n, turned)) for n, p in where.items()]  # its own spot too: it must leave it
    rows += [(p[0], p[1], obs["objects"][n]["size"][0] / 2, obs["objects"][n]["size"][1] / 2)
             for n, p in targets.items() if n != obj]
    box = obs.get("box")
    if box:
        rows.append((box["position"][0], box["position"][1], box["size"][0] / 2 + BOX_WALL,
                     box["size"][1] / 2 + BOX_WALL))
    o = obs["objects"][obj]
    px, py = _points(Rules(), PARK_NEAR)
    ok = _clear(px, py, (o["size"][0] / 2, o["size"][1] / 2), np.array(rows, dtype=float).reshape(-1, 4))
    if not ok.any():
        return None
    i = int(np.argmax(ok))
    return [round(float(px[i]), 4), round(float(py[i]), 4), o["size"][2] / 2]


def order_moves(place: Placement, movers: list[str]) -> tuple[list[Move], list[str]]:
    """The moves to `place`'s targets for `movers` (objects whose target differs from where they start)."""
    obs = place.start
    where = {n: [float(v) for v in o["position"]] for n, o in obs["objects"].items()}
    targets = {m: place.decided[m] for m in movers}
    pending = list(movers)
    moves: list[Move] = []
    notes: list[str] = []
    parked: set[str] = set()
    turned: set[str] = set()  # set down by a move: square to the axes

    def in_way(m: str) -> list[str]:
        return [o for o in pending if o != m and _blocks(obs, m, targets[m], o, where[o], turned)]

    def carrying(m: str) -> bool:
        return any(o != m and _on(obs, o, where[o], m, where[m], turned) for o in pending)

    while pending:
        ready = [m for m in pending if not any(s in pending for s in place.level.get(m, ("table", ()))[1])
                 and not in_way(m) and not carrying(m)]
        if ready:
            m = ready[0]
            kind, supports = place.level.get(m, ("table", ()))
            moves.append(Move(m, list(targets[m]), "park" if m in place.aside else
                              {"on": "stack_on", "box": "in_box"}.get(kind, "place"), tuple(supports)))
            where[m] = list(targets[m])
            turned.add(m)
            pending.remove(m)
            continue
        # set aside one that stands where another must go (and carries nothing), at a spot clear of all
        # the first, in the moves' order, that stands in another's way (in a swap or a ring, the first of them)
        blockers = {o for m in pending for o in in_way(m)}
        blocker = next((o for o in pending if o in blockers and o not in parked and not carrying(o)), None)
        spot = None if blocker is None else _parking(obs, blocker, where, {m: targets[m] for m in pending}, turned)
        if blocker is None or spot is None:
            notes.append("the targets block each other and no free spot was found to set one aside: "
                         "the moves are in no safe order")
            m = pending.pop(0)
            moves.append(Move(m, list(targets[m]), "place"))
            where[m] = list(targets[m])
            continue
        parked.add(blocker)
        moves.append(Move(blocker, spot, "park"))
        where[blocker] = spot
        turned.add(blocker)
    return moves, notes
