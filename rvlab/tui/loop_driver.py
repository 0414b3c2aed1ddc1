"""The learning loop's thread under the lab (`LoopRunner`): builds the session, runs the loop, and stops and
closes them on request; it tells the app what happened only by posting messages (`rvlab.tui.messages`).

Why an object the app holds, not a part mixed into it: it is handed everything it uses (the settings, the
session factory, the person's approval policy, how many tasks to run, the app's `post`, how to make an event pump, the log path, a
status callback) and owns the state of the loop's side (the session, whether a loop runs, its end, the
lab's closing), so a reader can follow each call without the app. Nothing here imports textual: the
handlers of its messages are the app's (`app.LabApp.on_session_ready` and friends).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any, Callable

from rvlab.config import Settings
from rvlab.tui.bridge import EventPump, PersonApproval
from rvlab.tui.errors import describe
from rvlab.tui.history import RunHistory
from rvlab.tui.messages import LoopEnded, LoopFailed, SessionReady
from rvlab.tui.sessions import SessionFactory

STARTING_TEXT = "starting: loading the simulator, sandbox and skill library…"


def summary_text(summary: dict[str, Any] | None, history: RunHistory) -> str:
    """'k of n tasks succeeded' from the loop's summary (tasks is a list of per-task dicts) or the history."""
    s = summary or {}
    tasks = s.get("tasks")
    if isinstance(tasks, list):
        done = [t for t in tasks if isinstance(t, dict) and not t.get("skipped")]
        ok = sum(1 for t in done if t.get("success"))
        skipped = len(tasks) - len(done)
        return f"{ok} of {len(done)} tasks succeeded" + (f", {skipped} skipped" if skipped else "")
    return f"{history.n_success} of {history.n_tasks} tasks succeeded"


class LoopRunner:
    """The loop's daemon thread and the session it runs on; see the module docstring."""

    def __init__(self, settings: Callable[[], Settings], session_factory: SessionFactory, policy: PersonApproval,
                 n_tasks: Callable[[], int | None], post: Callable[[Any], Any], new_pump: Callable[[], EventPump],
                 log_path: Path, status: Callable[[str, str], None]) -> None:
        self.settings = settings
        self.n_tasks = n_tasks  # read after the session is made: a resumed session sets what is left
        self.session_factory = session_factory
        self.policy = policy
        self.post = post
        self.new_pump = new_pump
        self.log_path = log_path
        self.status = status  # (text, kind) for the lab's loop state, from the loop's thread
        self.session: Any = None
        self.pump = new_pump()
        self.running = False
        self.closing = False
        self.done = threading.Event()
        self.done.set()
        self.session_lock = threading.Lock()  # `session` installed vs the lab closing (`mark_closing`)
        self.thread: threading.Thread | None = None

    def start(self) -> bool:
        """Start a run in a new thread; False (nothing started) while one runs or the lab is closing."""
        if self.running or self.closing:
            return False
        self.running = True
        self.done.clear()
        self.policy.reset()
        # A daemon thread rather than a Textual worker: thread workers run in asyncio's default executor, which
        # the app joins at exit, and a loop blocked in a long LLM call must not keep the lab from closing.
        self.thread = threading.Thread(target=self._run, name="rvlab-loop", daemon=True)
        self.thread.start()
        return True

    def _run(self) -> None:
        try:
            if self.session is None and not self._open_session():
                return
            try:
                summary = self.session.loop.run(self.n_tasks())
            except BaseException as exc:
                self.post(LoopFailed(describe(exc, self.log_path), "run"))
                return
            summary = summary if isinstance(summary, dict) else None
            # the policy's "stop" also ends a run, without setting the loop's own cancel flag
            cancelled = bool(summary and summary.get("cancelled")) or self.policy.cancelled
            self.post(LoopEnded(summary, cancelled))
        finally:
            self.done.set()

    def _open_session(self) -> bool:
        """Build the session (posting SessionReady); False if it failed or the lab began to close meanwhile."""
        self.status(STARTING_TEXT, "busy")
        try:
            self.pump = self.new_pump()
            session = self.session_factory(self.settings(), self.pump, self.policy)
        except BaseException as exc:
            self.post(LoopFailed(describe(exc, self.log_path), "start"))
            return False
        with self.session_lock:  # as the lab's closing marks itself (`mark_closing`)
            late = self.closing
            if not late:
                self.session = session
        if late:
            # The lab began to close while this session was being built: its shutdown found no session to
            # close and may have stopped waiting for this thread. Nothing runs on it (a run started here wrote
            # to a record and a world the shutdown then closed under it); release it here.
            try:
                session.close()
            except Exception:
                pass
            return False
        self.post(SessionReady())
        return True

    def control(self, what: str, on_error: Callable[[BaseException], None]) -> None:
        """`loop.stop_attempt()` / `loop.cancel()` off the UI thread (killing the worker and restoring take
        time); an error goes to `on_error` (from that thread)."""
        session = self.session
        if session is None:
            return

        def run() -> None:
            try:
                getattr(session.loop, what)()
            except Exception as exc:
                on_error(exc)

        threading.Thread(target=run, name=f"rvlab-{what}", daemon=True).start()

    def stop(self, wait_s: float) -> bool:
        """Cancel the loop and wait for its thread to end (from a worker thread or at exit)."""
        self.policy.cancel()
        session = self.session
        if session is not None and not self.done.is_set():
            try:
                session.loop.cancel()
            except Exception:
                pass
        return self.done.wait(wait_s)

    def mark_closing(self) -> None:
        """From now on the lab is closing. Under the lock the loop thread takes to install a session it has just
        built: either that session is in `session` before this returns (the shutdown cancels and closes it),
        or the loop thread sees the lab closing and releases the session itself, running nothing on it."""
        with self.session_lock:
            self.closing = True

    def close_session(self) -> None:
        with self.session_lock:
            session, self.session = self.session, None
        self.pump.close()
        if session is not None:
            try:
                session.close()
            except Exception:
                pass
