"""What a predicate asks of the final state, declared as data: the solver's input.

Why: the meaning of a check used to be spread over the modules that had to act on it (where an object rests,
which objects move, what a row implies). Here each predicate says once what it constrains, in a small set of
kinds the solver handles without knowing which predicate produced them, so a new combination of predicates
needs no new rule. Every constraint remembers the index of the check it came from (`source`), so a conflict
names the checks. Lengths in metres; axes "x", "y" (and "z" where stated).

A constraint that one pick-and-place meets by itself declares how (`one_move`, a `OneMove`): the learned-skill
cover (rvlab.agents.skill_cover) matches a skill learned on such a check to a sub-goal by it, so a new predicate
whose constraint is a placement is covered with no table of predicate names to extend.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

__all__ = ["Aligned", "AtHeight", "Constraint", "FixedPoint", "Inside", "Kept", "LeftToSkill", "Offset", "OnTable",
           "OneMove", "Ordered", "Raised", "RestsOn"]


@dataclass(frozen=True)
class OneMove:
    """How one pick-and-place meets a constraint by itself: the solver's move (`move`, a kind of
    rvlab.goals.sequence.Move: place, stack_on, in_box); `point`: the spot is a point the check writes, so a skill
    doing it must take that point as an argument; `shared`: several objects may share the place, each at a spot
    the solver picks, so a skill that takes no spot does it only for the place's one occupant."""
    move: str
    point: bool = False
    shared: bool = False


@dataclass(frozen=True)
class Constraint:
    source: int  # index of the check in the goal
    one_move: ClassVar[OneMove | None] = None  # None: no single pick-and-place meets it by itself

    def objects(self) -> tuple[str, ...]:
        raise NotImplementedError


@dataclass(frozen=True)
class FixedPoint(Constraint):
    """The object's centre at (x, y), and at height z when z is given."""
    one_move: ClassVar[OneMove | None] = OneMove("place", point=True)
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
    one_move: ClassVar[OneMove | None] = OneMove("stack_on")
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
    one_move: ClassVar[OneMove | None] = OneMove("in_box", shared=True)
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
