"""The solver's working state: where each decided object stands, as an observation the checks can read.

Why its own module: candidate generation, the search and the move ordering all need the same three facts about
a partial placement (where each decided object's centre is, its footprint there, what rests on what), and the
goal's own checks are evaluated on it directly, so "does this spot work" is always answered by the predicates
themselves, never by a second copy of their geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from rvlab.goals.geometry import half_extents_xy

__all__ = ["Placement", "footprint"]


def footprint(o: Mapping[str, Any]) -> tuple[float, float]:
    return half_extents_xy(o)


@dataclass
class Placement:
    """The decided objects (static ones and those the search has placed) over the start observation."""
    start: Mapping[str, Any]
    decided: dict[str, list[float]] = field(default_factory=dict)  # name -> centre
    moved: set[str] = field(default_factory=set)  # decided names set down by a move (yaw 0)
    level: dict[str, tuple[str, tuple[str, ...]]] = field(default_factory=dict)  # name -> (kind, supports)
    halves: dict[str, tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=dict)
    # name -> (footprint half extents as it started, set down square to the axes): shared by copies
    aside: set[str] = field(default_factory=set)  # objects no check names, set aside from where a target goes

    def __post_init__(self) -> None:
        if not self.halves:
            for n, o in self.start["objects"].items():
                self.halves[n] = (footprint(o), (o["size"][0] / 2, o["size"][1] / 2))

    def copy(self) -> "Placement":
        return Placement(self.start, dict(self.decided), set(self.moved), dict(self.level), self.halves, set(self.aside))

    def half(self, name: str) -> tuple[float, float]:
        """Half extents of `name`'s footprint where it is decided (square to the axes once moved)."""
        return self.halves[name][1 if name in self.moved else 0]

    def centre(self, name: str) -> list[float]:
        return self.decided[name] if name in self.decided else self.start["objects"][name]["position"]

    def obj(self, name: str) -> dict[str, Any]:
        o = dict(self.start["objects"][name])
        if name in self.decided:
            o["position"] = self.decided[name]
            if name in self.moved:
                o["yaw"] = 0.0
        return o

    def observation(self) -> dict[str, Any]:
        """The start observation with every decided object where it was decided (undecided ones where they
        started), released."""
        return {**self.start, "objects": {n: self.obj(n) for n in self.start["objects"]}, "holding": None}

    def top(self, name: str) -> float:
        o = self.obj(name)
        return float(o["position"][2]) + float(o["size"][2]) / 2

    def something_on(self, name: str, besides: str = "") -> bool:
        """Does a decided object stand over `name` (footprints overlapping, centre higher)?"""
        bx, by, bz = self.centre(name)
        hx, hy = self.half(name)
        quarter = self.start["objects"][name]["size"][2] / 4
        for other in self.decided:
            if other in (name, besides):
                continue
            qx, qy = self.half(other)
            q = self.decided[other]
            if q[2] > bz + quarter and abs(q[0] - bx) < hx + qx and abs(q[1] - by) < hy + qy:
                return True
        return False
