"""The LLM critic and the verdict policy that combines it with the programmatic checks.

Two independent judges: the checks (`rvlab.goals.vocabulary`) measure the final state against the task's
predicates; the LLM critic reads the same task, the before/after positions, the run's outcome and logs, and
answers `{success, reasoning, confidence}`. It is not shown the checks' results, so agreement means
something. The reference system trusted its LLM critic alone; rvlab reports both and their agreement.

Policies (`settings.loop.verdict_policy`):
- `checks_veto` (default): where there are checks they decide, so a failed check fails the attempt
  whatever the LLM says, and passed checks are not overruled by a critic reading the same numbers less
  reliably; a task with no checks (a person's free-text request) is decided by the critic. Every
  disagreement is recorded in the verdict.
- `checks_only`: the checks alone; no checks means not verified (failure).
- `critic_only`: the LLM critic alone (the reference system's behaviour).
- `both_agree`: success only when the checks pass and the critic says success.

API: `Critic(llm, settings).judge(task, pre, post, code, result) -> CriticResult`, `parse_verdict`,
`decide(check_results, critic_verdict, policy) -> Verdict`, `CRITIC_SCHEMA`.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.agents.llm.base import LLMBackend, TokenCallback
from rvlab.agents.proposal import TaskProposal
from rvlab.agents.reflection import describe_outcome, field_of, logs_text, state_changes
from rvlab.choices import VERDICT_POLICIES, CriticMode, VerdictPolicy
from rvlab.config import Settings
from rvlab.goals.vocabulary import CheckResult

Obs = Mapping[str, Any]
POLICIES = VERDICT_POLICIES  # rvlab.choices: the one list (config validation and the Settings screen read it too)

CRITIC_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "success": {"type": "boolean"},
        "reasoning": {"type": "string"},
        "confidence": {"type": "number", "minimum": 0, "maximum": 1},
    },
    "required": ["success", "reasoning", "confidence"],
    "additionalProperties": False,
}


@dataclass
class CriticVerdict:
    success: bool
    reasoning: str
    confidence: float
    parsed: bool = True  # False: the reply was unusable, so there is no critic verdict

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class CriticResult:
    verdict: CriticVerdict
    call: prompts.LLMCall


@dataclass
class Verdict:
    success: bool
    checks_passed: bool | None  # None: the task had no checks
    critic_success: bool | None  # None: no usable critic verdict
    agreement: bool | None  # None unless both judges gave a verdict
    policy: VerdictPolicy
    reason: str
    checks: list[dict[str, Any]] = field(default_factory=list)  # each CheckResult as a dict, for the record
    critic: dict[str, Any] | None = None  # the critic's verdict as a dict

    @property
    def disagreement(self) -> bool:
        return self.agreement is False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


_TRUE = {"true", "yes", "success", "succeeded", "achieved", "pass", "passed", "1"}
_FALSE = {"false", "no", "failure", "failed", "fail", "not achieved", "0"}
_WORD_CONFIDENCE = {"high": 0.9, "medium": 0.6, "moderate": 0.6, "low": 0.3}


def _as_bool(value: Any) -> bool | None:
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        v = value.strip().lower()
        if v in _TRUE:
            return True
        if v in _FALSE:
            return False
    return None


def _as_confidence(value: Any) -> float:
    if isinstance(value, str):
        v = value.strip().lower().rstrip("%")
        if v in _WORD_CONFIDENCE:
            return _WORD_CONFIDENCE[v]
        try:
            value = float(v)
        except ValueError:
            return 0.5
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value:
        return 0.5
    value = float(value)
    if 1 < value <= 100:
        value /= 100
    return min(1.0, max(0.0, value))


def parse_verdict(text: str) -> CriticVerdict:
    """`{success, reasoning, confidence}` from a reply, tolerating prose, fences and loose types."""
    try:
        data = prompts.extract_json(text, prefer_keys=("success",))
    except prompts.JSONExtractError:
        data = None
    if data is not None:
        success = _as_bool(data.get("success"))
        if success is not None:
            reasoning = data.get("reasoning", data.get("reason", ""))
            return CriticVerdict(success, prompts.one_line(reasoning, 600), _as_confidence(data.get("confidence", 0.5)))
    m = re.search(r'"?success"?\s*[:=]\s*"?(true|false)"?', text or "", re.I)
    if m:
        return CriticVerdict(m.group(1).lower() == "true", prompts.one_line(text, 600), 0.5)
    return CriticVerdict(False, "unusable critic reply: " + prompts.one_line(text, 200), 0.0, parsed=False)


def build_prompt(task: TaskProposal, pre: Obs | None, post: Obs | None, code: str = "",
                 result: Any = None) -> str:
    """The critic judges the world, not the code: `code` is accepted for callers but not shown (about 400
    tokens a call, and what the code claims is exactly what the critic must not take on trust)."""
    pre = pre if pre is not None else field_of(result, "pre")
    post = post if post is not None else field_of(result, "post")
    return prompts.render(
        "critic", task=task.to_prompt_text(),
        pre=prompts.format_observation(pre) if pre else "(unknown)",
        post=prompts.format_observation(post) if post else "(unknown)",
        changes="\n".join(state_changes(pre, post)) or "(nothing moved)",
        execution=describe_outcome(result), logs=logs_text(result))


class Critic:
    """The LLM judge; one call per executed attempt."""

    def __init__(self, llm: LLMBackend, settings: Settings) -> None:
        self.llm, self.settings = llm, settings

    def judge(self, task: TaskProposal, pre: Obs | None = None, post: Obs | None = None,
              code: str = "", result: Any = None, *, on_token: TokenCallback | None = None) -> CriticResult:
        text = build_prompt(task, pre, post, code, result)
        call = prompts.ask(self.llm, self.settings, "critic", text, json_schema=CRITIC_SCHEMA, on_token=on_token)
        return CriticResult(verdict=parse_verdict(call.response.text), call=call)


def _first_failed(results: Sequence[CheckResult]) -> str:
    failed = [r for r in results if not r.passed]
    return f"{len(failed)} of {len(results)} checks failed (first: {failed[0].detail})" if failed else ""


CRITIC_DECIDES: dict[str, Callable[[bool | None], bool]] = {
    "checks_veto": lambda passed: passed is None,  # checks decide when there are any
    "checks_only": lambda passed: False,  # the critic never decides
    "critic_only": lambda passed: True,
    "both_agree": lambda passed: passed is True,  # failed or missing checks fail whatever the critic says
}
"""Per verdict policy: can the critic's answer change the verdict, given the checks' outcome (all passed: True,
one failed: False, no checks: None)? `decide` is the table this must agree with (a test checks every case)."""


def checks_outcome(check_results: Sequence[CheckResult]) -> bool | None:
    """All passed (True), one failed (False), or no checks (None): what a verdict policy reads of the checks."""
    return None if not check_results else all(r.passed for r in check_results)


def critic_decides(policy: VerdictPolicy, checks_passed: bool | None) -> bool:
    """Whether asking the critic can change the verdict: `loop.critic = when_it_decides` asks only then."""
    return CRITIC_DECIDES[policy](checks_passed)


def should_ask_critic(mode: CriticMode, policy: VerdictPolicy, check_results: Sequence[CheckResult]) -> bool:
    """`loop.critic` over one attempt: always, only without checks, or only where the answer can decide."""
    if mode == "always":
        return True
    if mode == "when_unchecked":
        return not check_results
    return critic_decides(policy, checks_outcome(check_results))


NOT_ASKED = {"when_unchecked": "the critic was not asked (loop.critic = when_unchecked)",
             "when_it_decides": "the critic was not asked (its answer could not change this verdict)"}
"""What a verdict's reason says when `loop.critic` skipped the critic on purpose (the first wording is in
recorded prompts: kept as it was)."""


def decide(check_results: Sequence[CheckResult], critic_verdict: CriticVerdict | None,
           policy: VerdictPolicy = "checks_veto", critic_asked: bool = True,
           critic_mode: CriticMode = "when_unchecked") -> Verdict:
    """Combine the two judges under `policy`; see the module docstring for the table. `critic_asked` False:
    the critic was skipped on purpose (`critic_mode`, `loop.critic`), which the reason says."""
    if policy not in POLICIES:
        raise ValueError(f"unknown verdict policy {policy!r}; policies are {', '.join(POLICIES)}")
    checks_passed = checks_outcome(check_results)
    critic_success = critic_verdict.success if critic_verdict is not None and critic_verdict.parsed else None
    agreement = None if checks_passed is None or critic_success is None else checks_passed == critic_success
    n = len(check_results)
    checks_text = ("no programmatic checks" if checks_passed is None else
                   f"all {n} checks passed" if checks_passed else _first_failed(check_results))
    critic_text = (NOT_ASKED.get(critic_mode, NOT_ASKED["when_unchecked"]) if not critic_asked else
                   "no usable critic verdict" if critic_success is None else
                   f"the critic said {'success' if critic_success else 'failure'} "
                   f"(confidence {critic_verdict.confidence:.2f})")  # type: ignore[union-attr]
    note = "; judges disagree (recorded)" if agreement is False else ""

    if policy == "checks_veto":
        if checks_passed is None:
            success = bool(critic_success)
            reason = f"{checks_text}, so the critic decides: {critic_text}"
        else:
            success = checks_passed
            reason = f"{checks_text}; {critic_text}{note}"
    elif policy == "checks_only":
        success = bool(checks_passed)
        reason = f"{checks_text}" + ("" if checks_passed is not None else ": not verified") + \
            (f"; {critic_text}{note}" if critic_success is not None else "")
    elif policy == "critic_only":
        success = bool(critic_success)
        reason = f"{critic_text}; {checks_text}{note}"
    else:  # both_agree
        success = bool(checks_passed) and bool(critic_success)
        reason = f"{checks_text}; {critic_text}{note}" + ("" if success else "; both must say success")
    return Verdict(success=success, checks_passed=checks_passed, critic_success=critic_success, agreement=agreement,
                   policy=policy, reason=reason, checks=[r.to_dict() for r in check_results],
                   critic=critic_verdict.to_dict() if critic_verdict is not None else None)
