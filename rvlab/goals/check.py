"""A typed check: one validated, normalised check of a task, bound to its predicate class.

Why a type: checks used to travel as dicts through every agent, each reading `c.get("check")` and looking the
predicate up again. A `Check` is made once, where a task enters (the curriculum's proposal, a task file,
`rvlab solve --checks`, the lab's edit: `parse_checks`), from a check that validated; inside the core it is
what a task's checks are (`TaskProposal.checks`). It is a read-only mapping of its normalised arguments, so code
that reads a check's fields (the decomposition, the solver, the scripted stand-in) reads it unchanged, and
`to_dict()` gives exactly the normalised dict, key order included, for the edges (files, JSON, prompts,
recordings, events), so every prompt and recorded event stays byte-identical.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Collection, Iterator, Sequence

from rvlab.goals.constraints import Constraint, OnTable, OneMove
from rvlab.goals.geometry import CheckError
from rvlab.goals.predicates import REGISTRY, CheckResult, GoalPredicate, evaluate_normalised, normalize

__all__ = ["Check", "as_check", "parse_check", "to_dicts"]

Obs = Mapping[str, Any]
NO_SCENE: Obs = {"objects": {}, "holding": None, "box": None}
"""The observation a check's own constraints are read in: none (a learned task's checks come without theirs)."""


@dataclass(frozen=True, eq=False)
class Check(Mapping[str, Any]):
    """One check: its predicate (from the registry) and its normalised arguments (`check` first)."""

    predicate: GoalPredicate
    _data: dict[str, Any] = field(repr=False)

    @property
    def name(self) -> str:
        return self.predicate.name

    # ------------------------------------------------------------------------------ a read-only mapping
    def __getitem__(self, key: str) -> Any:
        value = self._data[key]
        return list(value) if isinstance(value, list) else value  # a reader cannot change the check

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"Check({self._data!r})"

    def to_dict(self) -> dict[str, Any]:
        """The normalised dict (the shape of files, prompts and recordings), a copy the caller may change."""
        return copy.deepcopy(self._data)

    # ---------------------------------------------------------------------------------- its meaning
    @property
    def goal(self) -> bool:
        """Asks for a change (False for guards such as `unchanged` and `on_table`)."""
        return self.predicate.goal

    @property
    def moved_objects(self) -> list[str]:
        """The objects this check asks to move (targets and supports excluded)."""
        return self.predicate.moved(self._data)

    @property
    def named_point(self) -> tuple[float, ...] | None:
        """The target point the check writes out in its own numbers (an `at`'s xyz, a `near_xy`'s xy), else None."""
        return self.predicate.named_point(self._data)

    def involved(self, obs: Obs) -> list[str]:
        return self.predicate.involved(self._data, obs)

    def constraints(self, obs: Obs, source: int) -> list[Constraint]:
        return self.predicate.constraints(self._data, obs, source)

    def own_constraints(self) -> list[Constraint]:
        """The constraints the check declares in its own numbers, read with no scene (`NO_SCENE`): a place
        computed from a scene (a relation's) is none; [] when the predicate needs a scene to say anything."""
        try:
            return self.constraints(NO_SCENE, 0)
        except (CheckError, KeyError):
            return []

    @property
    def one_move(self) -> OneMove | None:
        """The one pick-and-place that meets this check by itself: the `one_move` every constraint it declares in
        its own numbers names; None when one names none (an order, a height, a rest on the table), they differ
        (a tower: its bottom on the table, the others on supports), or it declares none without a scene.
        Why: which learned skill covers a sub-goal (agents.skill_cover) follows from what its learned task's
        checks constrain, not from their names."""
        moves = {type(c).one_move for c in self.own_constraints()}
        return moves.pop() if len(moves) == 1 else None

    @property
    def rests_on_table(self) -> str | None:
        """The object a guard check asks only to rest on the table (its one constraint an `OnTable`), else None.
        Why: a small model writes it for every object of a tower; the repair drops it where another check puts
        the object elsewhere, and the curriculum refuses it as a contradiction in a check given so."""
        cons = [] if self.goal else self.own_constraints()
        return cons[0].obj if len(cons) == 1 and isinstance(cons[0], OnTable) else None

    def evaluate(self, pre: Obs, post: Obs) -> CheckResult:
        """The named result with measured numbers; never raises (the registry's `evaluate`)."""
        return evaluate_normalised(self.predicate, self._data, pre, post)


def parse_check(raw: Any, objects: Collection[str] | None = None) -> tuple[Check | None, list[str]]:
    """A check as written (a file's table, a model's JSON object, a person's edit) -> (Check, []) when it
    validates against the vocabulary (and the scene's objects when given), else (None, problems)."""
    if isinstance(raw, Check) and objects is None:
        return raw, []
    normalised, problems = normalize(raw, objects)
    if problems:
        return None, problems
    return Check(REGISTRY[normalised["check"]], normalised), []


def as_check(raw: Mapping[str, Any]) -> Check:
    """A check already known to be valid (a recording, a run directory, the ladder's own rungs) as a Check;
    ValueError naming the problem when it is not."""
    check, problems = parse_check(raw)
    if check is None:
        raise ValueError("invalid check: " + "; ".join(problems))
    return check


def to_dicts(checks: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Checks for an edge (JSON, a prompt, a recording): each as its plain normalised dict."""
    return [c.to_dict() if isinstance(c, Check) else dict(c) for c in checks]
