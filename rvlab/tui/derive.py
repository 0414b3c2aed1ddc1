"""Typed text -> a task with checks, for the lab: the phrase rules first, then the session's LLM.

No textual here: the dialog runs `derive_task` in a worker thread (the LLM call takes seconds to minutes)
and only shows what comes back. `rvlab.agents.words.proposal_from_user_text` does the work; this module
adds what the lab needs around it: whether the model will be asked (to say so before it is), where the
checks came from, and a critic-only task to fall back on when no checks could be derived.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

@dataclass
class DeriveContext:
    """What deriving checks needs from the session; every part is optional (before the session is built the
    lab has no LLM, and free text then becomes a critic-only task)."""

    observation: dict[str, Any]
    completed: list[str] = field(default_factory=list)
    llm: Any = None
    settings: Any = None
    library: Any = None

    @property
    def model(self) -> str:
        """The curriculum role's model, to name in "asking the model … for checks"."""
        if self.llm is None:
            return ""
        if getattr(self.llm, "name", "") == "scripted":
            return "scripted"
        try:
            return str(self.settings.llm.model_for("curriculum"))
        except Exception:
            return str(getattr(self.llm, "name", ""))

    def library_items(self) -> list[Any]:
        """The library's skills for the curriculum prompt; a damaged library only loses that context."""
        try:
            return list(self.library.list()) if self.library is not None else []
        except Exception:
            return []


@dataclass
class Derived:
    """The outcome: `proposal` (a dict for `ProposalDecision`) is None when nothing valid came back."""

    text: str
    proposal: dict[str, Any] | None
    problems: list[str]
    origin: str  # given | phrase_rules | llm | none (see INTERFACES: checks_origin)
    llm_calls: int = 0


def asks_model(text: str, ctx: DeriveContext) -> bool:
    """True when `derive_task` will call the LLM: free text the phrase rules do not cover, and an LLM."""
    stripped = text.strip()
    if not stripped or stripped.startswith("{") or ctx.llm is None or ctx.settings is None:
        return False
    from rvlab.agents.curriculum import checks_from_request

    return checks_from_request(stripped, ctx.observation) is None


def derive_task(text: str, ctx: DeriveContext, on_token: Callable[[str], None] | None = None) -> Derived:
    """`proposal_from_user_text` with the session's LLM and settings, labelled with where its checks came from."""
    from rvlab.agents.words import proposal_from_user_text

    stripped = text.strip()
    model_asked = asks_model(stripped, ctx)
    result = proposal_from_user_text(stripped, ctx.observation, ctx.completed, llm=ctx.llm, settings=ctx.settings,
                                     library=ctx.library_items() if model_asked else (), on_token=on_token)
    calls = len(getattr(result, "calls", []) or [])
    proposal = result.proposal.to_dict() if result.proposal is not None else None
    if stripped.startswith("{"):
        origin = "given"
    else:  # without the model, checks can only have come from the phrase rules (or there are none)
        origin = "llm" if model_asked else "phrase_rules"
    origin = str(getattr(result, "checks_origin", None) or origin)  # the core's own label, when it gives one
    if proposal is not None:
        if not proposal.get("checks"):
            origin = "none"
        proposal["source"] = "user"
        proposal["checks_origin"] = origin
    return Derived(stripped, proposal, list(result.problems), origin, calls)


def critic_only_task(text: str, completed: list[str]) -> dict[str, Any]:
    """The typed text as a task without checks: what the person can still run (or add checks to) when none
    could be derived. Labelled critic-only wherever it is shown."""
    from rvlab.agents import prompts
    from rvlab.agents.curriculum import TaskProposal, user_task_name

    one_line = prompts.one_line(text, 400)
    task = TaskProposal(name=user_task_name(text, completed), description=one_line, success_criteria=one_line,
                        checks=[], difficulty=3, source="user").to_dict()
    task["checks_origin"] = "none"
    return task


__all__ = ["DeriveContext", "Derived", "asks_model", "critic_only_task", "derive_task"]
