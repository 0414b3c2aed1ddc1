"""Judging a derivation of a generated phrasing without physics, and counting the outcomes (`rvlab bench words`).

Why without physics: what is measured is the translation of words into checks, not the arm. The goal solver's
predicted end state for the *derived* checks (rvlab.goals.solver: every moved object at its target) is what a
run that verifies those checks would end in; the *intended* checks, which the deriver never saw, judge it
(`checks.evaluate_all(intended, pre, predicted)`). So a derivation that names another object or another target
is `wrong` (valid, solvable, verified by its own checks, and still not what the person meant: the worst case,
nothing in a run says so), one that yields no valid or solvable checks is `refused` (a run would be critic-only
or stop), and `meant` is the rest. A check only a skill achieves (a joint, a yaw, a place inside a fixture) is
not in the prediction: it is meant when the derivation holds the same check (the same arguments, numbers
within its tolerance).

What it cannot see: a derivation weaker than the request whose prediction happens to meet the intended checks
counts as meant; the bench judges one predicted end state, not every state the derived checks allow.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

from rvlab.goals import agreement
from rvlab.goals.agreement import same_check
from rvlab.goals.phrasing import WAYS, Phrasing

__all__ = ["ORIGINS", "OUTCOMES", "Derivation", "Deriver", "Judgement", "judge", "same_check", "tally"]

Obs = Mapping[str, Any]
OUTCOMES = ("meant", "wrong", "refused")
ORIGINS = ("rules", "model", "none")
"""Where derived checks came from: the phrase rules, the `words` model role, or nowhere (no valid checks)."""


@dataclass
class Derivation:
    """What a deriver made of one phrasing: the checks (as it wrote them), their origin, and its cost."""
    checks: list[dict[str, Any]]
    origin: str = "none"
    problems: list[str] = field(default_factory=list)
    llm_calls: int = 0
    tokens: int = 0
    llm_s: float = 0.0
    selected: list[str] = field(default_factory=list)  # selectors resolved on the start scene ("... = name")


Deriver = Callable[[Phrasing, Obs], Derivation]
"""Phrasing, start observation -> derivation (the bench's real one runs rvlab solve's; tests inject others)."""


@dataclass
class Judgement:
    outcome: str  # one of OUTCOMES
    reason: str = ""  # refused: why (no checks, invalid, a solver status); wrong: the intended checks failing
    status: str = ""  # the solver's status for the derived checks ("" when they did not validate)
    failed: list[str] = field(default_factory=list)  # wrong: each failing intended check's detail

    def to_dict(self) -> dict[str, Any]:
        return {"outcome": self.outcome, "reason": self.reason, "status": self.status, "failed": self.failed}


def skill_part(intended: Sequence[Mapping[str, Any]], obs: Obs) -> set[int] | None:
    """The intended checks only a skill achieves (rvlab.goals.agreement.skill_part)."""
    return agreement.skill_part(intended, obs)


def judge(intended: Sequence[Mapping[str, Any]], derived: Sequence[Any], obs: Obs,
          left: Iterable[int] = ()) -> Judgement:
    """`derived` checks judged by `intended` on the derived goal's predicted end state (the goal model's one
    reading, rvlab.goals.agreement.read_against); `left` the intended checks a skill achieves (`skill_part`)."""
    reading = agreement.read_against(intended, derived, obs, left)
    if reading.refused:
        return Judgement("refused", reading.refused, reading.status)
    if reading.failed:
        return Judgement("wrong", "; ".join(f.split(":")[0] for f in reading.failed), reading.status, reading.failed)
    return Judgement("meant", "", reading.status)


def _bucket() -> dict[str, Any]:
    return {"n": 0, **{o: 0 for o in OUTCOMES}}


def _shares(b: dict[str, Any]) -> dict[str, Any]:
    return {**b, **{f"{o}_share": round(b[o] / b["n"], 4) if b["n"] else None for o in OUTCOMES}}


def tally(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Counts and shares of the outcomes: overall, by origin, by predicate kind (a phrasing counts under every
    kind its intended checks hold) and by how it referred to objects (under every way it used)."""
    total = _bucket()
    by: dict[str, dict[str, dict[str, Any]]] = {"origin": {o: _bucket() for o in ORIGINS}, "kind": {},
                                                 "reference": {w: _bucket() for w in WAYS}}
    for r in rows:
        keys = {"origin": [r["origin"]], "kind": r["kinds"], "reference": r["ways"]}
        for b in [total] + [by[k].setdefault(v, _bucket()) for k, vs in keys.items() for v in vs]:
            b["n"] += 1
            b[r["outcome"]] += 1
    return {"overall": _shares(total), **{f"by_{k}": {v: _shares(b) for v, b in sorted(d.items()) if b["n"]}
                                          for k, d in by.items()}}
