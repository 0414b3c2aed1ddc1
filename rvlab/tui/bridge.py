"""The two threads' meeting point: the person as the loop's approval policy, and the loop's events into the app.

The loop runs in a worker thread. It calls `PersonApproval.review_*`, which posts a `Request` to the app and
blocks that thread (never the UI) until the person decides or the run is cancelled. Events the loop emits go
through `EventPump`: ordinary events are posted in order; high-rate ones are coalesced so the UI never falls
behind: tokens are buffered and drained by one pending message, frames keep only the newest observation
(the frame renderer thread draws it at its own pace, see `render.py`).

Nothing here imports textual: the app hands in plain callables (`post`) so this module is testable alone.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Callable

from rvlab.approval import CodeDecision, ProposalDecision, StoreDecision, VerdictDecision
from rvlab.events import Event, Frame, TokenStreamed

STOP_DECISIONS: dict[str, Any] = {
    "proposal": ProposalDecision("stop"),
    "code": CodeDecision("stop"),
    "verdict": VerdictDecision("stop"),
    "store": StoreDecision("skip"),
}

WAITING_TEXT = {
    "proposal": "waiting for you: review the proposed task",
    "code": "waiting for you: review the skill code",
    "verdict": "waiting for you: review the verdict",
    "store": "waiting for you: store the skill?",
}


@dataclass
class Request:
    """One question the loop asks the person; `resolve` answers it (first answer wins, from any thread)."""

    kind: str  # proposal | code | verdict | store
    task_id: int
    attempt: int
    payload: dict[str, Any]
    _done: threading.Event = field(default_factory=threading.Event, repr=False)
    decision: Any = None

    def resolve(self, decision: Any) -> bool:
        if self._done.is_set():
            return False
        self.decision = decision
        self._done.set()
        return True

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)


class PersonApproval:
    """`rvlab.approval.ApprovalPolicy` for a person at the lab. `post(request)` must be thread-safe."""

    def __init__(self, post: Callable[[Request], None]) -> None:
        self._post = post
        self._lock = threading.Lock()
        self._cancelled = threading.Event()
        self.pending: Request | None = None

    # -- the policy (called from the loop's thread) ---------------------------------------------------------

    def review_proposal(self, task_id: int, proposal: dict[str, Any]) -> ProposalDecision:
        return self._ask(Request("proposal", task_id, 0, {"proposal": proposal}))

    def review_code(self, task_id: int, attempt: int, code: str, problems: list[str]) -> CodeDecision:
        return self._ask(Request("code", task_id, attempt, {"code": code, "problems": list(problems)}))

    def review_verdict(self, task_id: int, attempt: int, verdict: dict[str, Any]) -> VerdictDecision:
        return self._ask(Request("verdict", task_id, attempt, {"verdict": verdict}))

    def review_store(self, task_id: int, name: str, description: str) -> StoreDecision:
        return self._ask(Request("store", task_id, 0, {"name": name, "description": description}))

    def _ask(self, request: Request) -> Any:
        with self._lock:
            if self._cancelled.is_set():
                return STOP_DECISIONS[request.kind]
            self.pending = request
        self._post(request)
        while not request.wait(0.1):
            if self._cancelled.is_set():
                request.resolve(STOP_DECISIONS[request.kind])
        with self._lock:
            if self.pending is request:
                self.pending = None
        return request.decision

    # -- the person's side (any thread) --------------------------------------------------------------------

    def answer(self, decision: Any) -> bool:
        """Answer the pending request; False when nothing is pending (e.g. a double key press)."""
        with self._lock:
            request = self.pending
        return request.resolve(decision) if request is not None else False

    def cancel(self) -> None:
        """Every pending and future question is answered with stop (the run is being cancelled)."""
        with self._lock:
            self._cancelled.set()
            request = self.pending
        if request is not None:
            request.resolve(STOP_DECISIONS[request.kind])

    def reset(self) -> None:
        with self._lock:
            self._cancelled.clear()
            self.pending = None

    @property
    def cancelled(self) -> bool:
        return self._cancelled.is_set()


class EventPump:
    """The loop's `emit`: posts events to the app in order, coalescing tokens and frames.

    `post_event(event)` posts one ordinary event; `post_tokens()` posts a "tokens pending" message (the
    handler calls `drain_tokens`); `on_frame(observation)` hands the newest observation to the renderer.
    All three are called from the loop's thread and must be thread-safe (Textual's `post_message` is).
    """

    def __init__(self, post_event: Callable[[Event], None], post_tokens: Callable[[], None],
                 on_frame: Callable[[dict[str, Any]], None]) -> None:
        self._post_event = post_event
        self._post_tokens = post_tokens
        self._on_frame = on_frame
        self._lock = threading.Lock()
        self._tokens: list[tuple[int, int, str, str]] = []  # (task_id, attempt, role, text)
        self._tokens_posted = False
        self.closed = False
        self.counts: dict[str, int] = {}

    def __call__(self, event: Event) -> None:
        if self.closed:
            return
        self.counts[event.kind] = self.counts.get(event.kind, 0) + 1
        if isinstance(event, Frame):
            self._on_frame(event.observation)
            return
        if isinstance(event, TokenStreamed):
            with self._lock:
                self._tokens.append((event.task_id, event.attempt, event.role, event.text))
                if self._tokens_posted:
                    return
                self._tokens_posted = True
            self._post_tokens()
            return
        self._post_event(event)

    def drain_tokens(self) -> list[tuple[str, str]]:
        """The buffered tokens as (role, text) runs, consecutive pieces of one role joined."""
        with self._lock:
            tokens, self._tokens, self._tokens_posted = self._tokens, [], False
        runs: list[tuple[str, str]] = []
        for _, _, role, text in tokens:
            if runs and runs[-1][0] == role:
                runs[-1] = (role, runs[-1][1] + text)
            else:
                runs.append((role, text))
        return runs

    def close(self) -> None:
        self.closed = True
