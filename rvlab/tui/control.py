"""The slow half of the person's control over runs (`RunControl`): restarting a run and tearing the lab down,
each stopping the loop and closing the session off the UI thread.

Why an object the app holds: a new run (ctrl+n, settings applied, a retry) and quitting (ctrl+q, the app
unmounting) share this part, and it needs only what it is handed: the loop's runner (`LoopRunner`) and the
frame feed (`FrameFeed`, whose renderer stops last). The key bindings and the questions they ask stay the
app's thin `action_*` methods. Nothing here imports textual.
"""

from __future__ import annotations

import threading

from rvlab.tui.frames import FrameFeed
from rvlab.tui.loop_driver import LoopRunner

SHUTDOWN_WAIT_S = 8.0
NOT_STOPPED_TEXT = "the loop did not stop in time (a long LLM call?); try again"


class RunControl:
    """Stopping for a new run, and the one teardown; see the module docstring."""

    def __init__(self, runner: LoopRunner, frames: FrameFeed) -> None:
        self.runner = runner
        self.frames = frames
        self.teardown: threading.Thread | None = None

    def stop_for_restart(self, fresh: bool) -> bool:
        """(From a worker thread.) Stop the loop and, if `fresh`, close the session; False if the loop did not
        stop within SHUTDOWN_WAIT_S (the session is then left as it is)."""
        if not self.runner.stop(SHUTDOWN_WAIT_S):
            return False
        if fresh:
            self.runner.close_session()
        return True

    def start_teardown(self) -> threading.Thread:
        """The one teardown thread (`_shutdown`), started by a quit or when the app unmounts."""
        if self.teardown is None:
            self.teardown = threading.Thread(target=self._shutdown, name="rvlab-shutdown", daemon=True)
            self.teardown.start()
        return self.teardown

    def wait_closed(self, timeout: float) -> bool:
        """Wait up to `timeout` seconds for the teardown; True once the loop stopped and the session closed."""
        teardown = self.teardown
        if teardown is None:
            return True
        teardown.join(timeout)
        return not teardown.is_alive()

    def _shutdown(self) -> None:
        self.runner.mark_closing()
        self.runner.stop(SHUTDOWN_WAIT_S)
        self.runner.close_session()
        self.frames.stop()
