"""Background work that never keeps the lab's process alive after the person quits.

Textual runs `@work(thread=True)` jobs in asyncio's default executor, and `asyncio.run` joins that executor
when the app ends (Python's ThreadPoolExecutor also joins its threads at interpreter exit). So a job still
running at ctrl+q (loading the embedding model takes 12.5 s; a first skill search does the same) held the
process for its whole length after the screen was gone: quitting took 15 s on a loaded machine.

`DaemonExecutor` runs each job on a daemon thread and does not wait for it at shutdown. Work that must finish
(cancelling the loop, restoring the world, closing the run record) is not left to it: the lab's teardown has
its own thread, which `cmd_lab` waits for once the terminal is restored (`RunControl.wait_closed`).
Nothing here imports textual.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable


class DaemonExecutor(ThreadPoolExecutor):
    """An executor whose jobs run on daemon threads, one thread a job, and whose shutdown never waits.

    A ThreadPoolExecutor only by type (asyncio's `set_default_executor` accepts nothing else): its pool is never
    used, `submit` and `shutdown` are replaced."""

    def __init__(self, name: str = "rvlab-work") -> None:
        super().__init__(max_workers=1, thread_name_prefix=name)
        self.name = name
        self._closed = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        if self._closed:
            raise RuntimeError("cannot schedule new work after shutdown")
        future: Future = Future()

        def run() -> None:
            if not future.set_running_or_notify_cancel():
                return
            try:
                future.set_result(fn(*args, **kwargs))
            except BaseException as exc:  # the future carries it to whoever awaits the job
                future.set_exception(exc)

        threading.Thread(target=run, name=self.name, daemon=True).start()
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """No waiting: a job still running when the lab closes ends with the process."""
        self._closed = True
