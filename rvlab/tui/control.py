"""The person's control over runs (`RunControl`, mixed into LabApp): stop an attempt, cancel the run, start a
new one (ctrl+n), apply settings, and quit (ctrl+q) with the loop stopped, the session closed and the exit
status set.

Separate from app.py and loop_driver.py because these all go the other way, from a key press to the loop, and
share the slow part: stopping the loop and closing the session off the UI thread (`_stop_loop`,
`_close_session`), which both a new run and quitting need. The state used is set in LabApp.__init__.
"""

from __future__ import annotations

import threading
from typing import Any

from textual import work

from rvlab.config import Settings
from rvlab.tui.errors import describe

SHUTDOWN_WAIT_S = 8.0


class RunControl:
    """Starting, stopping and closing on the person's command (a mixin: `self` is the LabApp)."""

    def stop_attempt(self) -> None:
        if self.session is not None:
            self._control("stop_attempt")

    def _control(self, what: str) -> None:
        """`loop.stop_attempt()` / `loop.cancel()` off the UI thread (killing the worker and restoring take time)."""
        session = self.session

        def run() -> None:
            try:
                getattr(session.loop, what)()
            except Exception as exc:
                self.defer(self.show_problem, describe(exc, self.log_path))

        threading.Thread(target=run, name=f"rvlab-{what}", daemon=True).start()

    def action_cancel_run(self) -> None:
        """X (next to x, which stops only the attempt): the whole run ends, so ask first, as ctrl+n and ctrl+q do."""
        from rvlab.tui.screens.dialogs import ConfirmModal

        if not self.loop_running or isinstance(self.screen, ConfirmModal):
            return

        def done(yes: bool | None) -> None:
            if yes:
                self.cancel_run()

        self.push_screen(ConfirmModal("Cancel the whole run? The world is restored and the run's record is kept; "
                                      "x stops only the running attempt." + self._edit_note(), yes="Cancel run"),
                         done)

    def cancel_run(self) -> None:
        """End the run now (the person confirmed): withdraw the pending question and cancel the loop."""
        if not self.loop_running:
            return
        self.lab.keep_unsent_edit()  # before the question it answers is withdrawn
        self.policy.cancel()
        if self.session is not None:
            self._control("cancel")
        self.lab.set_loop_state("cancelling the run…", "busy")

    def action_new_run(self) -> None:
        from rvlab.tui.screens.dialogs import ConfirmModal

        if not self.loop_running:
            self._restart(fresh=self.settings_dirty or self.session is None or self.summary is not None)
            return

        def done(yes: bool | None) -> None:
            if yes:
                self._restart(fresh=True)

        self.push_screen(ConfirmModal("Cancel the current run and start a new one?" + self._edit_note(), yes="New run"),
                         done)

    def _edit_note(self) -> str:
        """The sentence a question that drops the run adds when the person's edit has not run."""
        return " Your unsent code edit is kept in the run directory (edits/)." if self.lab.unsent_edit() else ""

    def _restart(self, fresh: bool) -> None:
        self.lab.keep_unsent_edit()
        self.action_show_mode("lab")
        self.lab.set_loop_state("starting a new run…", "busy")
        self._restart_worker(fresh)

    @work(thread=True, exclusive=True, group="restart", exit_on_error=False)
    def _restart_worker(self, fresh: bool) -> None:
        if not self._stop_loop(SHUTDOWN_WAIT_S):
            self.defer(self.lab.set_loop_state, "the loop did not stop in time (a long LLM call?); try again", "error")
            return
        if fresh:
            self._close_session()
        self.settings_dirty = False
        self.defer(self.start_run)

    def apply_settings(self, settings: Settings, changed: dict[str, Any]) -> None:
        self.settings = settings
        self.person_changes.update(changed)
        if changed:
            self.settings_dirty = True
            self.notify("applied: " + ", ".join(f"{k}={v}" for k, v in changed.items())
                        + ("; they take effect in the next run (ctrl+n)" if self.session is not None else ""),
                        title="settings")
        else:
            self.notify("nothing changed", title="settings")

    # -- shutting down -------------------------------------------------------------------------------------------

    def _stop_loop(self, wait_s: float) -> bool:
        """Cancel the loop and wait for its worker to end (from a worker thread or at exit)."""
        self.policy.cancel()
        session = self.session
        if session is not None and not self._loop_done.is_set():
            try:
                session.loop.cancel()
            except Exception:
                pass
        return self._loop_done.wait(wait_s)

    def _mark_closing(self) -> None:
        """From now on the lab is closing. Under the lock the loop thread takes to install a session it has just
        built: either that session is in `self.session` before this returns (the shutdown cancels and closes
        it), or the loop thread sees the lab closing and releases the session itself, running nothing on it."""
        with self._session_lock:
            self._lab_closing = True

    def _close_session(self) -> None:
        with self._session_lock:
            session, self.session = self.session, None
        self.pump.close()
        if session is not None:
            try:
                session.close()
            except Exception:
                pass

    async def action_quit(self) -> None:
        """ctrl+q: while a run is going, ask first (as ctrl+n does); ctrl+q again in the question quits."""
        from rvlab.tui.screens.dialogs import ConfirmModal

        if self._lab_closing:
            return
        if self.loop_running and not isinstance(self.screen, ConfirmModal):
            def done(yes: bool | None) -> None:
                if yes:
                    self._close_lab()

            self.push_screen(ConfirmModal("Cancel the current run and quit the lab? The world is restored and "
                                          "the run's record is kept." + self._edit_note(), yes="Quit"), done)
            return
        self._close_lab()

    def _close_lab(self) -> None:
        """Quit now: the screen goes at once and the terminal is the person's again; cancelling the loop,
        restoring the world and closing the run record go on in the teardown thread, which `cmd_lab` waits
        for after the terminal is restored (on a loaded machine that took 15 s with the lab still drawn)."""
        if self._lab_closing:
            return
        self.lab.keep_unsent_edit()
        self._mark_closing()
        # a lab closed after an error ended its last run (a session that did not start: an unloadable scene, an
        # unexpected error; or a run an error stopped) is not a success: exit 1, as `rvlab --auto` does
        failed = self.last_problem is not None
        self._start_teardown()
        self.exit(return_code=1 if failed else 0)

    def _start_teardown(self) -> threading.Thread:
        """The one teardown thread (`_shutdown_lab`), started by a quit or when the app unmounts."""
        if self._teardown is None:
            self._teardown = threading.Thread(target=self._shutdown_lab, name="rvlab-shutdown", daemon=True)
            self._teardown.start()
        return self._teardown

    def wait_closed(self, timeout: float) -> bool:
        """Wait up to `timeout` seconds for the teardown; True once the loop stopped and the session closed."""
        teardown = self._teardown
        if teardown is None:
            return True
        teardown.join(timeout)
        return not teardown.is_alive()

    def _shutdown_lab(self) -> None:
        self._mark_closing()
        self._stop_loop(SHUTDOWN_WAIT_S)
        self._close_session()
        if self.renderer is not None:
            self.renderer.stop()

    def on_unmount(self) -> None:
        self._mark_closing()
        self.policy.cancel()
        self.pump.close()
        self._start_teardown()
