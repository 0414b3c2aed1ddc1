"""Direct reuse (issue 30): a task whose sub-goals verified library skills already do is tried with those calls
as its code, with no planner call.

Why: with a learned library most tasks are reuse (a stored skill called again, re-targeted), yet each waited
20-40 s for a small model to write a few lines around a call the decomposition had already computed. Voyager's
inference mode retrieves a verified skill and runs it; a library hit needs no generation.

When: every sub-goal is covered by one call of a learned sequence skill (`Decomposition.whole_call`), or each
sub-goal by a covering skill (`SubGoal.covered_by`) and each joint move, push and turn by a learned one, in the
decomposition's order, with at least one learned skill among them (a placement may be the seed skill's call
beside learned steps; placements alone, the seed skill's only, are the planner's); and every learned skill
called is verified (learned on a task judged by its checks, its last library run not failed).
The code is a small skill whose run() makes those calls, the call's arguments as run()'s keyword defaults (the
task's values, where the skill validation expects them), and it goes through the same validation, sandbox and
checks as any attempt. Building it is pure (`build_reuse`); the loop runs it (`rvlab.loop.attempts`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Sequence

from rvlab.agents.covering import Call, covering_calls
from rvlab.agents.skill_cover import is_position
from rvlab.agents.subgoals import SEED_PLACE, SEQUENCE_KEYWORDS, Decomposition

REUSE_TAG = "reuse"


@dataclass(frozen=True)
class ReusePlan:
    """The code of a direct-reuse attempt and what it reuses: `refs` are the called skills' NAME@V in call
    order (each once); `single` when the code is one call, so a verified attempt is that skill again."""

    code: str
    refs: tuple[str, ...]
    calls: tuple[Call, ...]

    @property
    def reused(self) -> str:
        """`NAME@V`, or several joined by ", " (the events', summary's and report's `reused`)."""
        return ", ".join(self.refs)

    @property
    def single(self) -> bool:
        return len(self.calls) == 1


def is_verified(record: Any) -> bool:
    """A learned skill the loop verified by a task's checks (a critic-only success is no proof), whose last run
    in this library (when there was one) did not fail."""
    provenance = getattr(record, "provenance", None)
    return (getattr(provenance, "source", None) == "learned" and getattr(provenance, "verdict", None) == "success"
            and bool(getattr(provenance, "checks", None)) and getattr(record, "status", "verified") != "failed")


def _is_seed_place(record: Any) -> bool:
    """The seed pick-and-place itself (the repository's, tested by its own tests): a placement's call."""
    return record.name == SEED_PLACE and getattr(getattr(record, "provenance", None), "source", None) == "seed"


def build_reuse(decomposition: Decomposition, library: Sequence[Any]) -> ReusePlan | None:
    """The direct-reuse code for this task, or None when verified library skills do not cover it. `library`:
    the records the decomposition's calls may name (every skill the loop lists)."""
    calls = covering_calls(decomposition)
    if not calls:
        return None
    by_name = {r.name: r for r in library}
    refs: list[str] = []
    for call in calls:
        record = by_name.get(call.skill)
        if record is None or not (is_verified(record) or _is_seed_place(record)):
            return None
        if record.ref not in refs:
            refs.append(record.ref)
    return ReusePlan(reuse_code(calls), tuple(refs), tuple(calls))


def reuse_code(calls: Sequence[Call]) -> str:
    """A skill whose run() makes `calls` in order and fails at the first that fails. One call keeps its own
    keywords as run()'s parameters; several calls of one skill that differ only in an object name and a position
    become a loop over a list of names and a list of targets (`_sequence_code`); other steps are numbered
    (`step2_cube_name`), so no two steps share a parameter."""
    sequence = _sequence_code(calls)
    if sequence is not None:
        return sequence
    several = len(calls) > 1
    params: list[str] = []
    body: list[str] = []
    for i, call in enumerate(calls, 1):
        names = [(f"step{i}_{k}" if several else k, k, v) for k, v in call.kwargs]
        params += [f"{p}={_literal(v)}" for p, _, v in names]
        args = "".join(f", {k}={p}" for p, k, _ in names)
        body += [f"    if not skills.call({json.dumps(call.skill)}{args}):",
                 f"        robot.log({json.dumps(f'{call.skill} failed' + (f' (step {i})' if several else ''))})",
                 "        return False"]
    skills = list(dict.fromkeys(c.skill for c in calls))
    description = (f"Do the task in one call of the verified skill {skills[0]}." if not several else
                   f"Do the task's {len(calls)} steps in order, each one call of a verified skill "
                   f"({', '.join(skills)}).")
    return _skill(skills, description, params, body)


def _sequence_code(calls: Sequence[Call]) -> str | None:
    """For two or more calls of one skill with the same keywords, where exactly one keyword names an object and
    one is a position in every call (the rest equal): run(robot, cube_names=[...], targets=[...], ...) looping
    over the calls. Why: that is the shape of a sequence skill (`skill_cover.sequence_params`), so a verified
    composite stored from it is offered again as one call for a later task of the same kind (`whole_call`),
    where numbered steps would fit no other task."""
    if len(calls) < 2 or len({c.skill for c in calls}) != 1:
        return None
    if len({tuple(k for k, _ in c.kwargs) for c in calls}) != 1:
        return None
    args = [dict(c.kwargs) for c in calls]
    keys = [k for k, _ in calls[0].kwargs]
    names = [k for k in keys if all(isinstance(a[k], str) for a in args) and len({a[k] for a in args}) == len(args)]
    places = [k for k in keys if all(is_position(a[k]) for a in args)]
    common = [k for k in keys if k not in names + places]
    if len(names) != 1 or len(places) != 1 or any(a[k] != args[0][k] for a in args for k in common):
        return None
    names_kw, targets_kw = SEQUENCE_KEYWORDS
    (name_key,), (place_key,) = names, places
    skill = calls[0].skill
    params = [f"{names_kw}={_literal([a[name_key] for a in args])}",
              f"{targets_kw}={_literal([a[place_key] for a in args])}",
              *(f"{k}={_literal(args[0][k])}" for k in common)]
    call_args = "".join(f", {k}={k}" for k in common)
    body = [f"    for name, target in zip({names_kw}, {targets_kw}):",
            f"        if not skills.call({json.dumps(skill)}, {name_key}=name, {place_key}=target{call_args}):",
            f"            robot.log(f\"{skill} failed for {{name}}\")",
            "            return False"]
    return _skill([skill], f"Do each step with one call of the verified skill {skill}, object by object.", params,
                  body)


def _skill(skills: Sequence[str], description: str, params: Sequence[str], body: Sequence[str]) -> str:
    metadata = {"name": "reuse_" + "_then_".join(skills), "description": description, "tags": [REUSE_TAG]}
    signature = ", ".join(["robot", *params])
    return "\n".join([f"SKILL_METADATA = {json.dumps(metadata)}", "", "", f"def run({signature}):", *body,
                      "    return True", ""])


def _literal(value: Any) -> str:
    """A Python literal for a parsed argument (repr keeps strings, numbers, lists and booleans as Python)."""
    return repr(value)
