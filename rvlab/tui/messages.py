"""Messages the worker threads post into the app (Textual's `post_message` is thread-safe)."""

from __future__ import annotations

from typing import Any

from textual.message import Message

from rvlab.events import Event
from rvlab.tui.bridge import Request
from rvlab.tui.errors import Problem


class LoopEvent(Message):
    def __init__(self, event: Event) -> None:
        super().__init__()
        self.event = event


class TokensPending(Message):
    """Tokens are buffered in the pump; the handler drains them (one message however many tokens)."""


class ApprovalRequested(Message):
    def __init__(self, request: Request) -> None:
        super().__init__()
        self.request = request


class FrameRendered(Message):
    def __init__(self, observation: dict[str, Any], strips: Any) -> None:
        super().__init__()
        self.observation = observation
        self.strips = strips


class SessionReady(Message):
    pass


class LoopEnded(Message):
    def __init__(self, summary: dict[str, Any] | None, cancelled: bool = False) -> None:
        super().__init__()
        self.summary = summary
        self.cancelled = cancelled


class LoopFailed(Message):
    def __init__(self, problem: Problem, during: str) -> None:
        super().__init__()
        self.problem = problem
        self.during = during  # "start" (building the session) | "run"


class Deferred(Message):
    """Run `fn(*args)` on the UI thread. Workers use this rather than `call_from_thread`, which blocks the
    worker until the UI runs it, and so deadlocks a worker that is still running when the app exits."""

    def __init__(self, fn: Any, args: tuple[Any, ...], kwargs: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.fn = fn
        self.args = args
        self.kwargs = kwargs or {}
