"""The loop's plumbing, shared by every stage: its states, events out (the record first, then the session's
emit), cancellation from any thread, token streaming, frames, and the accounting of each LLM call.

`LoopContext` is a collaborator, not a base class: `rvlab.loop.learning.LearningLoop` makes one and hands it to
each stage (`proposing.Proposer`, `attempts.Attempts`, `judging.Judge`, `storing.Storer`) with the agent that
stage drives, so every stage's inputs are its constructor's and its methods' arguments, typed with the
Protocols of `rvlab.loop.ports`, and a reader can follow every call.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any, Callable

from rvlab import events as ev
from rvlab.agents.llm.timing import LLMTime

if TYPE_CHECKING:
    from rvlab.agents.llm.base import LLMBackend
    from rvlab.agents.prompts import LLMCall
    from rvlab.approval import ApprovalPolicy
    from rvlab.config import Settings
    from rvlab.loop.ports import Library, Runner, World
    from rvlab.loop.recording import RunRecord
    from rvlab.loop.run_state import TaskStats

STATES = ("idle", "proposing", "awaiting_proposal", "retrieving", "generating", "awaiting_code", "executing",
          "judging", "awaiting_verdict", "reflecting", "awaiting_store", "storing", "finished", "cancelled")

Emit = Callable[[ev.Event], None]


class Cancelled(BaseException):
    """The run was cancelled (by a person, or `stop` from a policy).

    A BaseException so that it passes through backends' and agents' `except Exception` handlers: raised
    from the token callback, it ends a streaming LLM call at once."""


class LoopContext:
    """What every stage shares: the settings, the backend, the world and sandbox runner (a given task in another
    scene replaces both), the library, the approval policy, the record, where the loop is (task, attempt,
    state), cancellation, and the LLM time the server reported. One per loop."""

    def __init__(self, settings: Settings, *, llm: LLMBackend, world: World, runner: Runner, library: Library,
                 policy: ApprovalPolicy, emit: Emit, record: RunRecord, frame_interval_s: float | None) -> None:
        self.settings, self.llm, self.world, self.runner, self.library = settings, llm, world, runner, library
        self.policy, self.record, self.frame_interval_s = policy, record, frame_interval_s
        self._emit = emit
        self.cancel_event = threading.Event()
        self.task_id = 0
        self.attempt = 0
        self.state = "idle"
        self.llm_time = LLMTime()  # what the server said about each call's time (a resume seeds it)

    def emit(self, event: ev.Event) -> None:
        self.record(event)
        self._emit(event)

    def set_state(self, state: str, detail: str = "") -> None:
        self.state = state
        self.emit(ev.StateChanged(self.task_id, self.attempt, state, detail))

    def notice(self, level: str, text: str, attempt: int | None = None) -> None:
        """A notice for the current task (at `attempt`, else the current one)."""
        self.emit(ev.Notice(self.task_id, self.attempt if attempt is None else attempt, level, text))

    def check_cancel(self) -> None:
        if self.cancel_event.is_set():
            raise Cancelled()

    def cancel(self) -> None:
        """Stop the run from any thread: the running attempt is killed and the world restored."""
        self.cancel_event.set()
        self.runner.stop()

    def token(self, role: str) -> Callable[[str], None]:
        def on_token(text: str) -> None:
            if self.cancel_event.is_set():
                raise Cancelled()
            self.emit(ev.TokenStreamed(self.task_id, self.attempt, role, text))

        return on_token

    def stop_requested(self) -> None:
        """A policy answered "stop": the same as cancel() from the loop's own thread."""
        self.cancel_event.set()
        raise Cancelled()

    def frame(self) -> None:
        """One frame of the current world (after a reset or restore), so a view never shows a stale scene."""
        if self.frame_interval_s:
            self.emit(ev.Frame(self.task_id, self.attempt, self.world.observation()))

    def called(self, stats: TaskStats, call: LLMCall) -> None:
        """One LLM call: counted in the task's figures and the run's LLM time, announced and recorded."""
        stats.add_call(call)
        r = call.response
        self.llm_time.add(call.role, r.latency_s, r.extra, r.prompt_tokens, r.completion_tokens)
        self.emit(ev.LLMCalled(self.task_id, self.attempt, call.role, r.model, r.backend, r.prompt_tokens,
                               r.completion_tokens, round(r.latency_s, 3)))
        self.record.llm_exchange(self.task_id, self.attempt, call)

    def models(self) -> dict[str, str]:
        """The model per role (in the summary, `run_started` and a stored skill's provenance)."""
        if self.llm.name == "scripted":
            return {role: "scripted" for role in self.settings.llm.roles}
        return {role: self.settings.llm.model_for(role) for role in self.settings.llm.roles}

    def library_summary(self) -> list[Any]:
        try:
            return list(self.library.list())
        except Exception:  # a damaged library must not stop learning; doctor repairs it
            return []
