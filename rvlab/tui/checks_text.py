"""Checks as a person reads and writes them in the lab: one readable line a check (`on_top(cube_yellow,
cube_blue)`), one JSON object a line to edit, and the curriculum's own validation of an edit.

Plain functions (no textual) so the task card, the verdict panel and both task dialogs say the same thing,
and the core's vocabulary (`rvlab.goals.vocabulary`) stays the only judge of what a valid check is.
"""

from __future__ import annotations

import json
from typing import Any, Mapping, Sequence

CRITIC_ONLY = "critic-only: no programmatic checks, judged by the LLM critic alone"

ORIGIN_TEXT = {
    "phrase_rules": "checks from the phrase rules",
    "llm": "checks from the model",
    "given": "checks as given",
    "none": CRITIC_ONLY,
}


def _value(v: Any) -> str:
    """Names bare, numbers short, lists bracketed: what a person would write on paper."""
    if isinstance(v, bool) or v is None:
        return json.dumps(v)
    if isinstance(v, float):
        return format(round(v, 4), "g")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, str):
        return v
    return json.dumps(v)


def readable_check(check: Any) -> str:
    """`on_top(cube_yellow, cube_blue)`: required arguments by position, optional ones only when they differ
    from the predicate's default (so a phrase rule's default tolerance does not clutter the line)."""
    if not isinstance(check, Mapping):
        return str(check)
    name = str(check.get("check", "?"))
    args = {k: v for k, v in check.items() if k != "check"}
    try:
        from rvlab.goals.vocabulary import PREDICATES

        pred = PREDICATES.get(name)
    except ImportError:  # pragma: no cover - the core is always there
        pred = None
    parts: list[str] = []
    if pred is not None:
        for arg in pred.args:
            if arg.name not in args:
                continue
            value = args.pop(arg.name)
            if arg.required:
                parts.append(_value(value))
            elif value is not None and value != arg.default:
                parts.append(f"{arg.name}={_value(value)}")
    parts += [f"{k}={_value(v)}" for k, v in args.items()]  # unknown arguments stay visible
    return f"{name}({', '.join(parts)})"


def checks_to_text(checks: Sequence[Any] | None) -> str:
    """The editor's text: one JSON object a line (short enough to read, exact enough to edit)."""
    return "\n".join(json.dumps(c) for c in checks or [])


def parse_checks_text(raw: str) -> tuple[list[Any] | None, list[str]]:
    """The editor's text -> checks, or None and why not. Accepts one object a line or one JSON list."""
    raw = raw.strip()
    if not raw:
        return [], []
    if raw.startswith("["):
        try:
            parsed = json.loads(raw)
        except json.JSONDecodeError as exc:
            return None, [f"checks: not JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})"]
        return (parsed if isinstance(parsed, list) else [parsed]), []
    checks: list[Any] = []
    for lineno, line in enumerate(raw.splitlines(), 1):
        if not line.strip():
            continue
        try:
            checks.append(json.loads(line))
        except json.JSONDecodeError as exc:
            return None, [f"checks line {lineno}: not JSON ({exc.msg} at column {exc.colno})"]
    return checks, []


def known_objects(observation: Mapping[str, Any] | None) -> list[str] | None:
    """The scene's object names to check names against (None: the scene is unknown, names are not checked)."""
    if not observation or not observation.get("objects"):
        return None
    from rvlab.goals import goal

    return list(goal.known_objects(observation))


def vocabulary_problems(checks: list[Any], observation: Mapping[str, Any] | None
                        ) -> tuple[list[dict[str, Any]], list[str]]:
    """`rvlab.goals.vocabulary.validate_checks` against the scene's names, then the goal solver's proof that the
    checks cannot hold together in this scene (`rvlab.agents.curriculum.unsatisfiable`): (normalised checks,
    problems). A problem here means the checks cannot be evaluated or can never pass together, so the lab
    refuses them (and keeps the text); what is only doubtful is an objection (`proposal_objections`)."""
    from rvlab.goals.vocabulary import validate_checks
    from rvlab.agents.curriculum import unsatisfiable

    normalised, problems = validate_checks(checks, known_objects(observation))
    if problems or observation is None or known_objects(observation) is None:
        return normalised, problems
    return normalised, unsatisfiable(checks, observation)


def proposal_objections(proposal: Mapping[str, Any], observation: Mapping[str, Any] | None,
                        completed: Sequence[str] = (), *, require_checks: bool = True) -> list[str]:
    """`rvlab.agents.curriculum.validate_proposal` (geometry, a goal, not already done). Objections, not
    errors: a person may know better, so the dialogs warn once and accept on a second save."""
    try:
        from rvlab.agents.curriculum import TaskProposal, validate_proposal
    except ImportError:  # pragma: no cover
        return []
    try:
        task = TaskProposal.from_dict(proposal)
    except (KeyError, TypeError, ValueError) as exc:
        return [f"not a task: {exc}"]
    if not observation:
        return []
    try:
        return list(validate_proposal(task, dict(observation), completed, require_checks=require_checks))
    except Exception as exc:  # validation must never take the lab down
        return [f"could not validate: {exc}"]


__all__ = ["CRITIC_ONLY", "ORIGIN_TEXT", "checks_to_text", "known_objects", "parse_checks_text",
           "proposal_objections", "readable_check", "vocabulary_problems"]
