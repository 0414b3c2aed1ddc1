"""How the lab gets its session: the default factory (a fresh `build_session`) and the one that continues a
run directory (`rvlab --resume`).

Separate from app.py because this is the seam between the lab and the loop package: the app only calls a
`SessionFactory` in its loop thread, and tests hand it their own. Nothing here imports textual.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol

from rvlab.config import Settings
from rvlab.events import Event


class CountsTasks(Protocol):
    """What a resumed session sets on the lab (`LabApp`, which imports this module: not imported here)."""

    n_tasks: int | None

SessionFactory = Callable[[Settings, Callable[[Event], None], Any], Any]
FRAME_INTERVAL_S = 0.05
"""Simulated seconds between the world's frames (20 a simulated second; the renderer draws at most 15 a wall
second, so flat-out runs are coalesced rather than queued)."""


def default_session_factory(settings: Settings, emit: Callable[[Event], None], policy: Any) -> Any:
    from rvlab.events import Notice
    from rvlab.loop import build_session

    def notify(text: str) -> None:
        level = "warning" if ("not pulled" in text or "no Ollama" in text or "retrying" in text) else "info"
        emit(Notice(0, 0, level, text))

    return build_session(settings, emit, policy, notify=notify, frame_interval_s=FRAME_INTERVAL_S)


def resumed_session_factory(run_dir: str, app: CountsTasks, overrides: dict[str, Any] | None = None) -> SessionFactory:
    """The first session continues `run_dir` (curriculum memory, counters, library; a half-finished attempt
    is re-run); later sessions (ctrl+n) start fresh."""
    used = False

    def factory(settings: Settings, emit: Callable[[Event], None], policy: Any) -> Any:
        nonlocal used
        if used:
            return default_session_factory(settings, emit, policy)
        used = True
        from rvlab.events import Notice
        from rvlab.runs.resume import open_resumed_session

        session, plan = open_resumed_session(run_dir, emit, policy, current=settings, overrides=overrides,
                                             notify=lambda text: emit(Notice(0, 0, "info", text)),
                                             frame_interval_s=FRAME_INTERVAL_S)
        app.n_tasks = plan.remaining
        emit(Notice(0, 0, "info", f"resuming {run_dir}: {plan.remaining} task(s) to go"))
        return session

    return factory
