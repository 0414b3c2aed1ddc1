"""Running the learning loop under the lab (`LoopDriver`, mixed into LabApp): the loop's daemon thread, and the
app's handlers for what that thread posts (session ready, events, streamed tokens, questions, the end).

Separate from app.py because this is the one direction of traffic from the loop to the screens: everything
here either runs in the loop's thread or answers one of its messages (`rvlab.tui.messages`). The person's
commands that start, stop and restart runs are `control.RunControl`; the state both use is set in
LabApp.__init__.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from textual import work

from rvlab.events import RunStarted, SkillStored
from rvlab.tui.bridge import WAITING_TEXT
from rvlab.tui.errors import describe
from rvlab.tui.history import RunHistory
from rvlab.tui.messages import ApprovalRequested, LoopEnded, LoopEvent, LoopFailed, SessionReady, TokensPending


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


class LoopDriver:
    """LabApp's side of the loop (a mixin: `self` is the LabApp)."""

    def start_run(self) -> None:
        if self.loop_running or self._lab_closing:
            return
        self.loop_running = True
        self._loop_done.clear()
        self.policy.reset()
        self.summary = None
        self.last_problem = None  # a new run: whatever ended the last one is behind us (set again if this fails)
        self.refresh_bindings()
        # A daemon thread rather than a Textual worker: thread workers run in asyncio's default executor, which
        # the app joins at exit, and a loop blocked in a long LLM call must not keep the lab from closing.
        self._loop_thread = threading.Thread(target=self._run_loop, name="rvlab-loop", daemon=True)
        self._loop_thread.start()

    def _run_loop(self) -> None:
        try:
            if self.session is None:
                self.defer(self.lab.set_loop_state, "starting: loading the simulator, sandbox and skill library…",
                           "busy")
                try:
                    self.pump = self._new_pump()
                    session = self.session_factory(self.settings, self.pump, self.policy)
                except BaseException as exc:
                    self.post_message(LoopFailed(describe(exc, self.log_path), "start"))
                    return
                with self._session_lock:  # as the lab's closing marks itself (`_mark_closing`)
                    late = self._lab_closing
                    if not late:
                        self.session = session
                if late:
                    # The lab began to close while this session was being built: its shutdown found no session
                    # to close and may have stopped waiting for this thread. Nothing runs on it (a run started
                    # here wrote to a record and a world the shutdown then closed under it); release it here.
                    try:
                        session.close()
                    except Exception:
                        pass
                    return
                self.post_message(SessionReady())
            try:
                summary = self.session.loop.run(self.n_tasks)
            except BaseException as exc:
                self.post_message(LoopFailed(describe(exc, self.log_path), "run"))
                return
            summary = summary if isinstance(summary, dict) else None
            # the policy's "stop" also ends a run, without setting the loop's own cancel flag
            cancelled = bool(summary and summary.get("cancelled")) or self.policy.cancelled
            self.post_message(LoopEnded(summary, cancelled))
        finally:
            self._loop_done.set()

    def on_session_ready(self, message: SessionReady) -> None:
        self.last_problem = None
        self._broadcast("on_session_ready")
        self._preload_embeddings()

    @work(thread=True, exclusive=True, group="embeddings", exit_on_error=False)
    def _preload_embeddings(self) -> None:
        """Load torch and the embedding model now, while the person reads the first proposal, and say so in
        the status line with the seconds so far and the last load's time (`rvlab.tui.timings`)."""
        from rvlab.tui.timings import EMBEDDING_LOAD, read_timing, write_timing

        embedder = getattr(self.library, "embedder", None)
        if embedder is None or getattr(embedder, "loaded", True):
            return
        home = self.settings.home_dir
        started = time.monotonic()
        self.defer(self._show_loading, "embedding model", started, read_timing(home, EMBEDDING_LOAD))
        try:
            embedder.load()
        except Exception as exc:
            self.defer(self._show_loading, "", 0.0, None)
            self.defer(self.notify, f"the embedding model did not load ({exc}); skill search will fail until it "
                       "does", title="embeddings", severity="warning")
            return
        write_timing(home, EMBEDDING_LOAD, time.monotonic() - started)
        self.defer(self._show_loading, "", 0.0, None)

    def _show_loading(self, what: str, started: float, last_s: float | None) -> None:
        """The status line's note while `what` loads, counting seconds (every second); '' ends it."""
        from rvlab.tui.timings import loading_note

        timer = self._loading_timer
        if timer is not None:
            timer.stop()
            self._loading_timer = None
        if not what:
            self.lab.set_note("")
            return

        def tick() -> None:
            self.lab.set_note(loading_note(what, time.monotonic() - started, last_s))

        tick()
        self._loading_timer = self.set_interval(1.0, tick)

    def on_loop_event(self, message: LoopEvent) -> None:
        if self._installed_screen("lab") is None:  # the app is shutting down: nothing to show it on
            return
        event = message.event
        if isinstance(event, RunStarted):
            self.history = RunHistory(live=True)
        try:
            self.history.add(event.to_dict())
        except Exception:
            pass
        kind = event.kind
        if kind == "execution_started":
            self.executing = True
        elif kind == "execution_finished":
            self.executing = False
        elif kind == "notice":
            level = getattr(event, "level", "info")
            self.notify(getattr(event, "text", ""), severity={"error": "error", "warning": "warning"}.get(
                level, "information"), timeout=8 if level != "info" else 4)
        self.lab.handle_event(event)
        if isinstance(event, SkillStored):
            self._broadcast("on_skill_stored")
        if kind in ("task_finished", "verdict_ready", "execution_finished", "proposal_ready", "run_started"):
            runs = self._installed_screen("runs")
            if runs is not None:
                runs.refresh_live()

    def on_tokens_pending(self, message: TokensPending) -> None:
        runs = self.pump.drain_tokens()
        if runs and self._installed_screen("lab") is not None:
            self.lab.handle_tokens(runs)

    def on_approval_requested(self, message: ApprovalRequested) -> None:
        request = message.request
        if request.done:
            return
        self.lab.handle_request(request)
        if self.current_mode != "lab":
            self.notify(f"{WAITING_TEXT[request.kind]} (esc goes back to the lab)", title="the loop is waiting")
        elif request.kind != "store":
            self.bell()

    def on_loop_ended(self, message: LoopEnded) -> None:
        self.loop_running = False
        self.executing = False
        self.summary = message.summary
        result = summary_text(message.summary, self.history)
        if message.cancelled:
            text = f"run cancelled ({result}); the world was restored; ctrl+n starts a new run"
        else:
            text = f"run finished: {result}; ctrl+n starts a new run"
        self.lab.request_done()
        self.lab.set_loop_state(text, "done")

    def on_loop_failed(self, message: LoopFailed) -> None:
        self.loop_running = False
        self.executing = False
        problem = message.problem
        self.last_problem = problem
        self.lab.request_done()
        self.lab.set_loop_state(f"{problem.title.lower()}: {problem.message}", "error")
        if self._lab_closing:
            return
        actions: list[tuple[str, str]] = [("retry", "Retry"), ("settings", "Settings (F4)"), ("close", "Close")]
        if problem.kind == "llm" and self.settings.llm.backend != "scripted":
            actions.insert(0, ("scripted", "Use the scripted stand-in"))
        self.show_problem(problem, actions, self._after_problem)

    def _after_problem(self, choice: str | None) -> None:
        if choice == "scripted":
            self.settings.llm.backend = "scripted"
            self._restart(fresh=True)
        elif choice == "retry":
            self._restart(fresh=self.session is None or self.last_problem is not None)
        elif choice == "settings":
            self.action_show_mode("settings")
