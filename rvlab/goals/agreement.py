"""Whether one goal means another, judged without physics: the one reading for `rvlab bench words` (a derived goal
judged by the intended one) and for deriving a person's words several times (`loop.words_agreement`: derivations
that mean each other agree).

How: the goal solver's predicted end state for the *derived* checks (every moved object at its target) is what a
run that verifies them would end in; the *intended* checks judge it. A check only a skill achieves (a joint, a
yaw, a place inside a fixture) is not in the prediction: it is met when the derived goal holds the same check
(the same arguments, numbers within its tolerance). What it cannot see: a derived goal weaker than the intended
one whose one prediction happens to meet it.

API: `Reading`, `read_against(intended, derived, obs, left)`, `skill_part(intended, obs)`, `same_check(a, b)`,
`agree(a, b, obs)`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from rvlab.goals import vocabulary as ck
from rvlab.goals.args import DEFAULT_TOL, is_number
from rvlab.goals.check import to_dicts
from rvlab.goals.goal import known_objects
from rvlab.goals.solver import solve

__all__ = ["JUDGED", "Reading", "agree", "read_against", "same_check", "skill_part"]

Obs = Mapping[str, Any]
JUDGED = ("solved", "partial")
"""Solver statuses with a predicted end state to judge."""


@dataclass
class Reading:
    """The derived goal read against the intended one: `refused` (why) when it has no valid, solvable checks,
    else the intended checks it fails (none: it means the intended goal)."""
    refused: str = ""
    status: str = ""  # the solver's status for the derived checks ("" when they did not validate)
    failed: list[str] = field(default_factory=list)

    @property
    def means_it(self) -> bool:
        return not self.refused and not self.failed


def _close(a: Any, b: Any, tol: float) -> bool:
    if is_number(a) and is_number(b):
        return abs(float(a) - float(b)) <= tol + 1e-9
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, tol) for x, y in zip(a, b))
    return a == b


def same_check(intended: Mapping[str, Any], derived: Mapping[str, Any]) -> bool:
    """The same predicate with the same arguments, numbers within the intended check's tolerance."""
    if intended.get("check") != derived.get("check") or set(intended) != set(derived):
        return False
    tol = float(intended.get("tol", DEFAULT_TOL)) if is_number(intended.get("tol", DEFAULT_TOL)) else DEFAULT_TOL
    return all(k == "tol" or _close(v, derived[k], tol) for k, v in intended.items())


def skill_part(intended: Sequence[Mapping[str, Any]], obs: Obs) -> set[int] | None:
    """The intended checks only a skill achieves (not in a prediction); None when the solver gives the intended
    goal itself no prediction (then no derived goal can be read against it)."""
    solution = solve(intended, obs)
    return set(solution.left) if solution.status in JUDGED and solution.predicted is not None else None


def read_against(intended: Sequence[Mapping[str, Any]], derived: Sequence[Any], obs: Obs,
                 left: Iterable[int] = ()) -> Reading:
    """`derived` read against `intended` on the derived goal's predicted end state; `left` the intended checks a
    skill achieves (`skill_part`), matched against the derived checks instead."""
    if not derived:
        return Reading("no checks")
    normalised, problems = ck.validate_checks(list(derived), known_objects(obs))
    if problems:
        return Reading(f"invalid: {problems[0]}")
    solution = solve(normalised, obs)
    if solution.status not in JUDGED or solution.predicted is None:
        return Reading(solution.status, solution.status)
    skill = set(left)
    judged = [c for i, c in enumerate(intended) if i not in skill]
    failed = [r.detail for r in ck.evaluate_all(judged, obs, solution.predicted) if not r.passed]
    mine = to_dicts(normalised)
    failed += [f"{intended[i]['check']}: no derived check says it" for i in sorted(skill)
               if not any(same_check(intended[i], d) for d in mine)]
    return Reading("", solution.status, failed)


def agree(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]], obs: Obs) -> bool:
    """Two goals that mean each other: each one's predicted end state meets the other's checks."""
    for intended, derived in ((a, b), (b, a)):
        left = skill_part(intended, obs)
        if left is None or not read_against(intended, derived, obs, left).means_it:
            return False
    return True
