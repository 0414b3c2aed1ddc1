"""A goal's checks parsed once, for the solver and its search: normalised, their predicates, the constraints
they declare and the objects each involves.

Its own module because both rvlab.goals.solver and rvlab.goals.search read it (and the agents' decomposition,
through the solver's re-export).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from rvlab.goals.constraints import Constraint
from rvlab.goals.predicates import REGISTRY, GoalPredicate, normalize

__all__ = ["Goal", "known_objects"]

Obs = Mapping[str, Any]


def known_objects(obs: Mapping[str, Any]) -> list[str]:
    """What a check may name as an object in this observation (what `list_objects()` returns): the movable
    objects, then `box` if there is one."""
    return list(obs.get("objects") or {}) + (["box"] if obs.get("box") else [])


@dataclass
class Goal:
    """A goal's checks parsed once: normalised, their predicates, constraints and the objects involved."""
    checks: list[dict[str, Any]]
    preds: list[GoalPredicate]
    constraints: list[Constraint]
    involved: list[list[str]]
    problems: list[str]
    skill: frozenset[int] = frozenset()  # checks the skill achieves: not judged on the predicted state
    inside: Mapping[str, str] = field(default_factory=dict)  # object -> the fixture it is set down inside

    @classmethod
    def parse(cls, checks: Sequence[Mapping[str, Any]], obs: Obs) -> "Goal":
        out, preds, cons, involved, problems = [], [], [], [], []
        names = known_objects(obs)
        for i, raw in enumerate(checks):
            c, ps = normalize(raw, names)
            problems += [f"checks[{i}]: {p}" for p in ps]
            if ps:
                continue
            pred = REGISTRY[c["check"]]
            out.append(c)
            preds.append(pred)
            cons += pred.constraints(c, obs, len(out) - 1)
            involved.append(pred.involved(c, obs))
        return cls(out, preds, cons, involved, problems)

    def describe(self, index: int) -> str:
        c = self.checks[index]
        return f"{c['check']}({', '.join(f'{k}={v}' for k, v in c.items() if k != 'check')})"
