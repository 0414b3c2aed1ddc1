"""The loop's plumbing, shared by every step: its states, events out (the record first, then the session's
emit), cancellation from any thread, token streaming, frames, and the accounting of each LLM call.

`LoopBase` declares the attributes the steps (`proposing`, `attempts`, `judging`, `storing`) rely on, typed
with the Protocols of `rvlab.loop.ports`; `rvlab.loop.learning.LearningLoop` sets them and drives the cycle.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any, Callable

from rvlab import events as ev

if TYPE_CHECKING:
    from rvlab.agents.critic import Critic
    from rvlab.agents.curriculum import Curriculum
    from rvlab.agents.llm.base import LLMBackend
    from rvlab.agents.llm.timing import LLMTime
    from rvlab.agents.planner import Planner
    from rvlab.agents.prompts import LLMCall
    from rvlab.agents.reflection import Reflector
    from rvlab.approval import ApprovalPolicy
    from rvlab.config import Settings
    from rvlab.loop.ports import Library, Recorder, Runner, World
    from rvlab.loop.run_state import CurriculumMemory, TaskStats
    from rvlab.loop.recording import RunRecord

STATES = ("idle", "proposing", "awaiting_proposal", "retrieving", "generating", "awaiting_code", "executing",
          "judging", "awaiting_verdict", "reflecting", "awaiting_store", "storing", "finished", "cancelled")

Emit = Callable[[ev.Event], None]


class Cancelled(BaseException):
    """The run was cancelled (by a person, or `stop` from a policy).

    A BaseException so that it passes through backends' and agents' `except Exception` handlers: raised
    from the token callback, it ends a streaming LLM call at once."""


class LoopBase:
    """The attributes every step uses, and the plumbing between them."""

    settings: Settings
    llm: LLMBackend
    world: World
    runner: Runner
    library: Library
    policy: ApprovalPolicy
    recorder: Recorder | None
    record: RunRecord
    curriculum: Curriculum
    planner: Planner
    critic: Critic
    reflector: Reflector
    memory: CurriculumMemory
    tasks: list[TaskStats]
    state: str
    run_id: str
    frame_interval_s: float | None
    llm_time: LLMTime
    given: list[Any] | None
    home_scene: tuple[str, int | None]
    switch_world: Callable[[str, int | None], None] | None
    _emit: Emit
    _cancel: threading.Event
    _task_id: int
    _attempt: int
    _decomposition: Any

    def emit(self, event: ev.Event) -> None:
        self.record(event)
        self._emit(event)

    def _state(self, state: str, detail: str = "") -> None:
        self.state = state
        self.emit(ev.StateChanged(self._task_id, self._attempt, state, detail))

    def _check_cancel(self) -> None:
        if self._cancel.is_set():
            raise Cancelled()

    def cancel(self) -> None:
        """Stop the run from any thread: the running attempt is killed and the world restored."""
        self._cancel.set()
        self.stop_attempt()

    def stop_attempt(self) -> None:
        self.runner.stop()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def _token(self, role: str) -> Callable[[str], None]:
        def on_token(text: str) -> None:
            if self._cancel.is_set():
                raise Cancelled()
            self.emit(ev.TokenStreamed(self._task_id, self._attempt, role, text))

        return on_token

    def _stop_requested(self) -> None:
        """A policy answered "stop": the same as cancel() from the loop's own thread."""
        self._cancel.set()
        raise Cancelled()

    def _frame(self) -> None:
        """One frame of the current world (after a reset or restore), so a view never shows a stale scene."""
        if self.frame_interval_s:
            self.emit(ev.Frame(self._task_id, self._attempt, self.world.observation()))

    def _called(self, stats: TaskStats, call: LLMCall) -> None:
        stats.add_call(call)
        r = call.response
        self.llm_time.add(call.role, r.latency_s, r.extra, r.prompt_tokens, r.completion_tokens)
        self.emit(ev.LLMCalled(self._task_id, self._attempt, call.role, r.model, r.backend, r.prompt_tokens,
                               r.completion_tokens, round(r.latency_s, 3)))
        self.record.llm_exchange(self._task_id, self._attempt, call)

    def models(self) -> dict[str, str]:
        """The model per role (in the summary, `run_started` and a stored skill's provenance)."""
        if self.llm.name == "scripted":
            return {role: "scripted" for role in self.settings.llm.roles}
        return {role: self.settings.llm.model_for(role) for role in self.settings.llm.roles}

    def _library_summary(self) -> list[Any]:
        try:
            return list(self.library.list())
        except Exception:  # a damaged library must not stop learning; doctor repairs it
            return []
