"""Reflection: turns a failed attempt into feedback the planner's next attempt can act on.

Why both a model's reflection and a mechanical summary: the facts (the error with its line, each failed
check with its measured numbers, what moved) are assembled here deterministically, so the next attempt
always sees them even when the reflection model rambles or returns no JSON; the model adds the diagnosis
(`analysis`, `root_cause`, `suggested_fixes`).

API: `Reflector(llm, settings).reflect(task, code, result, check_results, problems) -> ReflectionResult`,
`parse_reflection`, `state_changes`, `format_feedback`, `REFLECTION_SCHEMA`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.agents.llm.base import LLMBackend, TokenCallback
from rvlab.agents.proposal import TaskProposal
from rvlab.config import Settings
from rvlab.goals.vocabulary import CheckResult, format_results

Obs = Mapping[str, Any]
MOVE_EPS = 0.002  # displacements below this are simulation noise, not "moved"
MAX_LOG_LINES = 12
MAX_CODE_CHARS = 4000
STOPPED_OUTCOME = ("ended: stopped by the person before run() finished (not an error in the code; nothing was "
                   "judged and the world was put back as it was before the attempt)")
"""How a stopped attempt ended, in the reflection prompt and the next attempt's feedback. The sandbox reports
a stop as an error ("Stopped: ...") and a model reads any error as a line to fix; a person's stop is none."""

REFLECTION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "analysis": {"type": "string"},
        "root_cause": {"type": "string"},
        "suggested_fixes": {"type": "array", "items": {"type": "string"}, "maxItems": 5},
    },
    "required": ["analysis", "root_cause", "suggested_fixes"],
    "additionalProperties": False,
}


@dataclass
class Reflection:
    analysis: str
    root_cause: str
    suggested_fixes: list[str] = field(default_factory=list)
    parsed: bool = True  # False when the reply was not the requested JSON (then `analysis` is its text)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class ReflectionResult:
    reflection: Reflection
    call: prompts.LLMCall | None


def field_of(result: Any, name: str, default: Any = None) -> Any:
    """Read an ExecutionResult field whether it arrives as the dataclass or as its dict."""
    if result is None:
        return default
    if isinstance(result, Mapping):
        return result.get(name, default)
    return getattr(result, name, default)


def parse_reflection(text: str) -> Reflection:
    """The JSON reflection, or the reply's text as the analysis when it is not JSON."""
    try:
        data = prompts.extract_json(text, prefer_keys=("root_cause", "analysis"))
    except prompts.JSONExtractError:
        return Reflection(analysis=prompts.one_line(text, 600) or "(empty reflection)", root_cause="",
                          suggested_fixes=[], parsed=False)
    fixes = data.get("suggested_fixes", [])
    if isinstance(fixes, str):
        fixes = [fixes]
    if not isinstance(fixes, list):
        fixes = []
    ok = isinstance(data.get("analysis"), str) and isinstance(data.get("root_cause"), str)
    return Reflection(analysis=prompts.one_line(data.get("analysis", ""), 600),
                      root_cause=prompts.one_line(data.get("root_cause", ""), 300),
                      suggested_fixes=[prompts.one_line(f, 300) for f in fixes[:5] if str(f).strip()], parsed=ok)


def state_changes(pre: Obs | None, post: Obs | None, eps: float = MOVE_EPS) -> list[str]:
    """What moved between two observations, one line an object, with positions to the millimetre."""
    if not pre or not post:
        return []
    lines = []
    before, after = pre.get("objects") or {}, post.get("objects") or {}
    for name, o in before.items():
        if name not in after:
            lines.append(f"{name}: missing after the attempt")
            continue
        p, q = o["position"], after[name]["position"]
        d = math.dist(p, q)
        if d > eps:
            lines.append(f"{name}: {prompts.fmt_vec(p)} -> {prompts.fmt_vec(q)} (moved {d:.3f} m, dz {q[2] - p[2]:+.3f})")
    if pre.get("holding") != post.get("holding"):
        lines.append(f"gripper holding: {pre.get('holding') or 'nothing'} -> {post.get('holding') or 'nothing'}")
    return lines


def describe_error(result: Any) -> str:
    """`NameError at line 7 (in stack_cubes): name 'cube' is not defined`, or ''."""
    error = field_of(result, "error")
    if not error:
        return ""
    get = (lambda k: error.get(k)) if isinstance(error, Mapping) else (lambda k: getattr(error, k, None))
    where = f" at line {get('line')}" if get("line") else ""
    skill = f" (in {get('skill')})" if get("skill") else ""
    return f"{get('type') or 'Error'}{where}{skill}: {get('message') or ''}".strip()


def describe_outcome(result: Any, problems: Sequence[str] = ()) -> str:
    """How the attempt ended, for the reflection and critic prompts."""
    if problems:
        return "The code was rejected before running:\n" + "\n".join(f"- {p}" for p in problems)
    if result is None:
        return "The code did not run."
    if field_of(result, "ended") == "stopped":
        return "\n".join([STOPPED_OUTCOME] + _sim_time_lines(result))
    lines = [f"ended: {field_of(result, 'ended', '?')}, returned: {field_of(result, 'returned')!r}"]
    error = describe_error(result)
    if error:
        lines.append(f"error: {error}")
    sim = field_of(result, "sim_time_s")
    if sim is not None:
        lines.append(f"simulated time: {float(sim):.1f} s")
    return "\n".join(lines)


def _sim_time_lines(result: Any) -> list[str]:
    sim = field_of(result, "sim_time_s")
    return [f"simulated time: {float(sim):.1f} s"] if sim is not None else []


def logs_text(result: Any, limit: int = MAX_LOG_LINES) -> str:
    """The attempt's last log lines, one line each, for prompts."""
    logs = [str(x) for x in (field_of(result, "logs") or [])]
    if len(logs) > limit:
        logs = [f"... ({len(logs) - limit} earlier lines)"] + logs[-limit:]
    return "\n".join(prompts.one_line(x, 300) for x in logs) or "(none)"


def _task_text(task: TaskProposal) -> str:
    return task.to_prompt_text()


def build_prompt(task: TaskProposal, code: str, result: Any = None,
                 check_results: Sequence[CheckResult] = (), problems: Sequence[str] = ()) -> str:
    changes = state_changes(field_of(result, "pre"), field_of(result, "post"))
    return prompts.render(
        "reflection", task=_task_text(task), code=(code or "(no code)")[:MAX_CODE_CHARS],
        outcome=describe_outcome(result, problems),
        failed_checks=format_results(check_results, only_failed=True) if check_results else "(not evaluated)",
        changes="\n".join(changes) or "(nothing moved)", logs=logs_text(result))


def format_feedback(attempt: int, *, problems: Sequence[str] = (), result: Any = None,
                    check_results: Sequence[CheckResult] = (), reflection: Reflection | None = None,
                    critic: Any = None) -> str:
    """The text the next planner attempt receives about attempt `attempt` (1-based).

    Always carries the facts: code problems found before running, the error with its line, the return
    value, each failed check with its numbers, what moved; then the reflection when there is one.
    """
    stopped = not problems and field_of(result, "ended") == "stopped"
    lines = [f"### Attempt {attempt} was stopped" if stopped else f"### Attempt {attempt} failed"]
    if stopped:
        lines.append(STOPPED_OUTCOME[0].upper() + STOPPED_OUTCOME[1:] + ".")
        logs = [str(x) for x in (field_of(result, "logs") or [])][-3:]
        if logs:
            lines.append("Last log lines: " + " | ".join(prompts.one_line(x, 160) for x in logs))
    elif problems:
        lines.append("The code was rejected before running:")
        lines += [f"- {p}" for p in problems]
    elif result is not None:
        error = describe_error(result)
        if error:
            lines.append(f"Error: {error}")
        lines.append(f"Ended: {field_of(result, 'ended', '?')}, run returned {field_of(result, 'returned')!r}")
        failed = [r for r in check_results if not r.passed]
        if failed:
            lines.append("Failed checks:")
            lines += [f"- {r.detail}" for r in failed]
        elif check_results:
            lines.append("All checks passed.")
            hint = moves_right_code_wrong(result)
            if hint:
                lines.append(hint)
        changes = state_changes(field_of(result, "pre"), field_of(result, "post"))
        if changes:
            lines.append("What moved: " + "; ".join(changes))
        logs = [str(x) for x in (field_of(result, "logs") or [])][-3:]
        if logs:
            lines.append("Last log lines: " + " | ".join(prompts.one_line(x, 160) for x in logs))
    if critic is not None and getattr(critic, "reasoning", ""):
        lines.append(f"Critic: {prompts.one_line(critic.reasoning, 300)}")
    if reflection is not None:
        if reflection.root_cause:
            lines.append(f"Root cause: {reflection.root_cause}")
        if reflection.analysis:
            lines.append(f"Analysis: {reflection.analysis}")
        if reflection.suggested_fixes:
            lines.append("Fix: " + " ".join(f"({i}) {f}" for i, f in enumerate(reflection.suggested_fixes, 1)))
    return "\n".join(lines)


def moves_right_code_wrong(result: Any) -> str:
    """The fix to name when every check passed but the attempt still failed because of run() itself.

    Seen with a 1.5B model: the cubes ended exactly where the task wanted, then its own verification code
    raised (it indexed target[2] of an [x, y] target) or returned False, and the next attempt rewrote the
    moves instead of the faulty line. Saying which part was right keeps the next attempt on the real bug.
    """
    ended, returned = field_of(result, "ended"), field_of(result, "returned")
    if ended == "returned" and returned:
        return ""
    if ended == "raised":
        what = f"then run() raised {describe_error(result) or 'an error'}"
    elif ended == "returned":
        what = f"then run() returned {returned!r} instead of True"
    else:
        return ""
    return (f"The objects ended where the task wants, but {what}, so the attempt failed. Keep the moves exactly "
            "as they were; fix only the code that checks the result, or return True once every skills.call "
            "returned True.")


class Reflector:
    """One reflection call per failed attempt."""

    def __init__(self, llm: LLMBackend, settings: Settings) -> None:
        self.llm, self.settings = llm, settings

    def reflect(self, task: TaskProposal, code: str, result: Any = None,
                check_results: Sequence[CheckResult] = (), problems: Sequence[str] = (), *,
                on_token: TokenCallback | None = None) -> ReflectionResult:
        text = build_prompt(task, code, result, check_results, problems)
        call = prompts.ask(self.llm, self.settings, "reflection", text, json_schema=REFLECTION_SCHEMA,
                           on_token=on_token)
        return ReflectionResult(reflection=parse_reflection(call.response.text), call=call)
