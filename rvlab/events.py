"""The learning loop's only output: typed, frozen, JSON-serialisable events.

The run log (`events.jsonl`) is these events as JSON lines, the lab is a view of the same stream and a
report is a fold over it, so every field is plain data (no host objects).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar


@dataclass(frozen=True)
class Event:
    kind: ClassVar[str] = "event"
    task_id: int
    attempt: int
    t: float = field(default_factory=time.time, kw_only=True)

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["kind"] = self.kind
        return data


@dataclass(frozen=True)
class RunStarted(Event):
    kind: ClassVar[str] = "run_started"
    run_id: str
    backend: str
    models: dict[str, str]
    scene: str
    seed: int | None
    settings: dict[str, Any]


@dataclass(frozen=True)
class ProposalReady(Event):
    kind: ClassVar[str] = "proposal_ready"
    proposal: dict[str, Any]  # name, description, success_criteria, checks, difficulty, required_skills


@dataclass(frozen=True)
class DecompositionReady(Event):
    """The approved task's sub-goals (attempt 0); recorded as attempts/<task>-0/decomposition.json."""

    kind: ClassVar[str] = "decomposition_ready"
    decomposition: dict[str, Any]  # subgoals: [{index, obj, action, target, support, text, covered_by, call}], notes


@dataclass(frozen=True)
class TokenStreamed(Event):
    kind: ClassVar[str] = "token_streamed"
    role: str
    text: str


@dataclass(frozen=True)
class LLMCalled(Event):
    kind: ClassVar[str] = "llm_called"
    role: str
    model: str
    backend: str
    prompt_tokens: int
    completion_tokens: int
    latency_s: float


@dataclass(frozen=True)
class CodeReady(Event):
    kind: ClassVar[str] = "code_ready"
    code: str
    problems: list[str]  # static validation problems (empty when the code may run)
    reused: str = ""  # direct reuse (rvlab.loop.direct_reuse): the NAME@V the code calls, no planner call; "" planned


@dataclass(frozen=True)
class ExecutionStarted(Event):
    kind: ClassVar[str] = "execution_started"
    skill_name: str


@dataclass(frozen=True)
class Frame(Event):
    kind: ClassVar[str] = "frame"
    observation: dict[str, Any]


@dataclass(frozen=True)
class LogLine(Event):
    kind: ClassVar[str] = "log_line"
    text: str


@dataclass(frozen=True)
class ExecutionFinished(Event):
    kind: ClassVar[str] = "execution_finished"
    result: dict[str, Any]  # ExecutionResult as a dict


@dataclass(frozen=True)
class VerdictReady(Event):
    kind: ClassVar[str] = "verdict_ready"
    verdict: dict[str, Any]  # checks, critic, agreement, policy decision


@dataclass(frozen=True)
class ReflectionReady(Event):
    kind: ClassVar[str] = "reflection_ready"
    reflection: dict[str, Any]  # analysis, root_cause, suggested_fixes


@dataclass(frozen=True)
class SkillStored(Event):
    kind: ClassVar[str] = "skill_stored"
    name: str
    version: int


@dataclass(frozen=True)
class TaskFinished(Event):
    kind: ClassVar[str] = "task_finished"
    summary: dict[str, Any]


@dataclass(frozen=True)
class RunFinished(Event):
    kind: ClassVar[str] = "run_finished"
    summary: dict[str, Any]


@dataclass(frozen=True)
class StateChanged(Event):
    """What the loop is doing or waiting for (the lab always shows it)."""

    kind: ClassVar[str] = "state_changed"
    state: str  # see rvlab.loop.STATES
    detail: str = ""


@dataclass(frozen=True)
class Notice(Event):
    """Something the user should see that is not an error of the skill (backend fallback, library locked)."""

    kind: ClassVar[str] = "notice"
    level: str  # info | warning | error
    text: str


EVENT_TYPES: dict[str, type[Event]] = {
    cls.kind: cls
    for cls in (RunStarted, ProposalReady, DecompositionReady, TokenStreamed, LLMCalled, CodeReady, ExecutionStarted,
                Frame, LogLine, ExecutionFinished, VerdictReady, ReflectionReady, SkillStored, TaskFinished,
                RunFinished, StateChanged, Notice)
}


def event_from_dict(data: dict[str, Any]) -> Event:
    data = dict(data)
    cls = EVENT_TYPES[data.pop("kind")]
    return cls(**data)
