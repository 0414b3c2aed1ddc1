"""What a predicate asks of the final state, declared as data: the solver's input.

Why: the meaning of a check used to be spread over the modules that had to act on it (where an object rests,
which objects move, what a row implies). Here each predicate says once what it constrains, in a small set of
kinds the solver handles without knowing which predicate produced them, so a new combination of predicates
needs no new rule. Every constraint remembers the index of the check it came from (`source`), so a conflict
names the checks. Lengths in metres; axes "x", "y" (and "z" where stated).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Aligned", "AtHeight", "Constraint", "FixedPoint", "Inside", "Kept", "LeftToSkill", "Offset", "OnTable",
           "Ordered", "Raised", "RestsOn"]


@dataclass(frozen=True)
class Constraint:
    source: int  # index of the check in the goal

    def objects(self) -> tuple[str, ...]:
        raise NotImplementedError


@dataclass(frozen=True)
class FixedPoint(Constraint):
    """The object's centre at (x, y), and at height z when z is given."""
    obj: str
    x: float
    y: float
    z: float | None
    tol: float

    def objects(self) -> tuple[str, ...]:
        return (self.obj,)


@dataclass(frozen=True)
class RestsOn(Constraint):
    """The object rests on every support (its bottom on their tops, footprints overlapping), released."""
    obj: str
    supports: tuple[str, ...]
    tol: float

    def objects(self) -> tuple[str, ...]:
        return (self.obj, *self.supports)


@dataclass(frozen=True)
class OnTable(Constraint):
    """The object rests on the table, released."""
    obj: str
    tol: float

    def objects(self) -> tuple[str, ...]:
        return (self.obj,)


@dataclass(frozen=True)
class Inside(Constraint):
    """The object lies inside the container (the scene's box), released."""
    obj: str
    container: str
    tol: float

    def objects(self) -> tuple[str, ...]:
        return (self.obj,)


@dataclass(frozen=True)
class Offset(Constraint):
    """`b` is `d` from `a`: along `axis` (|b - a| on that axis), or in the plane when axis is None."""
    a: str
    b: str
    d: float
    axis: str | None
    tol: float

    def objects(self) -> tuple[str, ...]:
        return (self.a, self.b)


@dataclass(frozen=True)
class Ordered(Constraint):
    """`b`'s coordinate on `axis` (x, y or z) exceeds `a`'s by at least `gap`."""
    a: str
    b: str
    axis: str
    gap: float

    def objects(self) -> tuple[str, ...]:
        return (self.a, self.b)


@dataclass(frozen=True)
class Aligned(Constraint):
    """The objects share the coordinate across `axis` (a row along x has equal y), within tol of their mean."""
    objs: tuple[str, ...]
    axis: str
    tol: float

    def objects(self) -> tuple[str, ...]:
        return self.objs


@dataclass(frozen=True)
class Kept(Constraint):
    """The objects stay where they are (within tol)."""
    objs: tuple[str, ...]
    tol: float

    def objects(self) -> tuple[str, ...]:
        return self.objs


@dataclass(frozen=True)
class Raised(Constraint):
    """The object's centre ends at least dz above where it started (an offset from its own start)."""
    obj: str
    dz: float

    def objects(self) -> tuple[str, ...]:
        return (self.obj,)


@dataclass(frozen=True)
class AtHeight(Constraint):
    """The object's centre ends at height z (within tol)."""
    obj: str
    z: float
    tol: float

    def objects(self) -> tuple[str, ...]:
        return (self.obj,)


@dataclass(frozen=True)
class LeftToSkill(Constraint):
    """What no placement of object centres achieves (a joint's state, an object's yaw, a place inside a drawer
    that must be opened first): the solver breaks it down no further and names the check as left to the skill,
    `why` saying what the skill has to do."""
    objs: tuple[str, ...]
    why: str

    def objects(self) -> tuple[str, ...]:
        return self.objs
