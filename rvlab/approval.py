"""Approval points of the learning loop, as an injected policy.

The loop asks the policy at each bracket of the data flow (proposal, code, verdict, store). `--auto` injects
`AutoApproval`; the lab injects a policy that waits for a person (it blocks the loop's worker thread, never
the UI). Decisions are plain dataclasses so they can be logged and replayed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol


@dataclass(frozen=True)
class ProposalDecision:
    action: str  # "approve" | "regenerate" | "skip" | "stop"
    proposal: dict[str, Any] | None = None  # an edited or typed proposal replaces the generated one


@dataclass(frozen=True)
class CodeDecision:
    action: str  # "approve" | "regenerate" | "skip" | "stop"
    code: str | None = None  # edited code replaces the generated code


@dataclass(frozen=True)
class VerdictDecision:
    action: str  # "accept" | "reject" | "override" | "retry" | "stop" | "ask_critic" (then asked again)
    success: bool | None = None  # with "override": the person's judgement
    note: str = ""


@dataclass(frozen=True)
class StoreDecision:
    action: str  # "store" | "skip"
    name: str | None = None
    description: str | None = None
    tags: list[str] = field(default_factory=list)


class ApprovalPolicy(Protocol):
    def review_proposal(self, task_id: int, proposal: dict[str, Any]) -> ProposalDecision: ...

    def review_code(self, task_id: int, attempt: int, code: str, problems: list[str]) -> CodeDecision: ...

    def review_verdict(self, task_id: int, attempt: int, verdict: dict[str, Any]) -> VerdictDecision: ...

    def review_store(self, task_id: int, name: str, description: str) -> StoreDecision: ...


class AutoApproval:
    """Approve everything: the verdict policy alone decides (headless runs, CI)."""

    def review_proposal(self, task_id: int, proposal: dict[str, Any]) -> ProposalDecision:
        return ProposalDecision("approve")

    def review_code(self, task_id: int, attempt: int, code: str, problems: list[str]) -> CodeDecision:
        return CodeDecision("approve")

    def review_verdict(self, task_id: int, attempt: int, verdict: dict[str, Any]) -> VerdictDecision:
        return VerdictDecision("accept")

    def review_store(self, task_id: int, name: str, description: str) -> StoreDecision:
        return StoreDecision("store")
