"""What a run counts and remembers, as plain dataclasses: per-task figures, the curriculum's memory, and where
an interrupted task stood.

Kept apart from the loop's machinery because they are also built outside it: `rvlab.runs.resume` folds a run
directory back into them (without a simulator, sandbox or backend), and reports read `TaskStats.to_dict()`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rvlab.agents.prompts import LLMCall


@dataclass
class TaskStats:
    """Per-task figures, the rows of the headless table and of reports."""

    task_id: int
    name: str
    difficulty: int = 0
    success: bool = False
    attempts: int = 0
    first_attempt_success: bool = False
    llm_calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    llm_latency_s: float = 0.0
    exec_wall_s: float = 0.0
    exec_sim_s: float = 0.0
    checks_passed: bool | None = None
    critic_success: bool | None = None
    disagreements: int = 0
    skill: str | None = None
    skipped: bool = False
    ended: str = ""
    checks_origin: str = ""  # given tasks: given | phrase_rules | llm | none
    critic_only: bool = False  # no programmatic checks: the LLM critic alone judged the task
    failure: str = ""  # why the task failed (the last attempt's failed check or error); "" on success
    scene: str = ""
    seed: int | None = None
    unstored: str = ""  # verified, but the library refused it: why, where its code is kept, the command to add it
    required_unresolved: list[str] = field(default_factory=list)  # required skills the library has no stand-in for
    same_as: str = ""  # verified but not stored: the library skill (ref) that does the same (rvlab.library.sameness)
    calls_learned: list[str] = field(default_factory=list)  # verified: the learned library skills its code calls
    reused: str = ""  # direct reuse tried (rvlab.loop.direct_reuse): the NAME@V it called, no planner call; "" none
    reuse_verified: bool = False  # that direct attempt verified the task (else a planned attempt took over)

    def add_call(self, call: LLMCall) -> None:
        self.llm_calls += 1
        self.prompt_tokens += call.response.prompt_tokens
        self.completion_tokens += call.response.completion_tokens
        self.llm_latency_s += call.response.latency_s

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["llm_latency_s"] = round(self.llm_latency_s, 3)
        data["exec_wall_s"] = round(self.exec_wall_s, 3)
        data["exec_sim_s"] = round(self.exec_sim_s, 3)
        return data


@dataclass
class CurriculumMemory:
    completed: list[str] = field(default_factory=list)
    failed: list[dict[str, Any]] = field(default_factory=list)
    completed_tasks: list[dict[str, Any]] = field(default_factory=list)  # name, description, difficulty

    def hardest(self) -> int:
        """The highest difficulty completed so far: the curriculum never proposes below it."""
        return max((int(t.get("difficulty") or 0) for t in self.completed_tasks), default=0)


@dataclass
class ResumePoint:
    """Where an interrupted task stood, read back from its run directory (`rvlab.runs.resume`).

    The loop re-enters the task instead of proposing a new one: `proposal` is the approved task (None: it
    was never approved, so propose again), `stats` already counts what was spent, `next_attempt` is the
    first attempt without a recorded outcome (it is re-run from the start), `feedback` is what the earlier
    attempts taught, and `decided` means the outcome is recorded and only the bookkeeping is left.
    `reused_first`: attempt 1 was direct reuse (no planner call), so the task has one attempt more.
    """

    task_id: int
    stats: TaskStats
    proposal: dict[str, Any] | None = None
    next_attempt: int = 1
    feedback: list[str] = field(default_factory=list)
    decided: bool = False
    reused_first: bool = False  # its attempt 1 was direct reuse: the planner's retries come after it
