"""Opening the lab from the command line: `cmd_lab` (`rvlab` with no subcommand) and `TerminalGuard`.

Separate from app.py because this is process-level work around the Textual app rather than inside it:
argument checks before the first paint (exit 2, one line), `--resume`, the terminal's file descriptors and
environment, and the exit status afterwards. cli.py launches
`rvlab.tui.launch:cmd_lab`; this module imports `rvlab.tui.app` (inside `cmd_lab`, so that `rvlab --help` never
loads textual), and app.py never imports this one.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from rvlab.config import Settings


TEARDOWN_QUIET_S = 0.5
"""A teardown shorter than this ends without a word; a longer one says what the shell prompt waits for."""
TEARDOWN_WAIT_S = 30.0
"""The longest the process waits for the loop to stop and the session to close after the lab has gone."""


def _web_driver() -> bool:
    """The lab runs under Textual's web driver (a tab of `rvlab serve`; textual-serve sets TEXTUAL_DRIVER)."""
    return os.environ.get("TEXTUAL_DRIVER", "").endswith(":WebDriver")


class TerminalGuard:
    """Keep stray output off the screen while the lab runs.

    Textual draws on `sys.__stderr__` and sizes the screen from `sys.__stdout__`. C libraries (pybullet
    prints its build time on import) and child processes (the sandbox worker) write straight to file
    descriptors 1 and 2, which would scribble over the screen. So: Textual gets private duplicates of the
    terminal descriptors, and fds 1 and 2 point at `<home>/lab-output.log` until the lab closes.
    """

    def __init__(self, log_path: Path) -> None:
        self.log_path = log_path
        self.saved: list[int] = []
        self.streams: tuple[Any, Any] | None = None

    def __enter__(self) -> "TerminalGuard":
        # COLUMNS/LINES in the environment would pin the size (Textual reads it through shutil on every
        # resize); the terminal itself knows better.
        # Under `rvlab serve` they must stay: Textual's web driver takes its first size from COLUMNS and ROWS
        # (the page's terminal, set by textual-serve), later ones from the browser. Without COLUMNS it started
        # 80 wide, and that start-up size could be applied after the browser's real one: the lab then stayed 80
        # columns wide in a wider page, an earlier full-width frame left over to the right of it.
        self.env = {} if _web_driver() else {k: os.environ.pop(k) for k in ("COLUMNS", "LINES") if k in os.environ}
        try:
            if not (os.isatty(1) and os.isatty(2)):
                return self
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            sys.stdout.flush()
            sys.stderr.flush()
            out_fd, err_fd = os.dup(1), os.dup(2)
            self.saved = [out_fd, err_fd]
            log_fd = os.open(self.log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            os.dup2(log_fd, 1)
            os.dup2(log_fd, 2)
            os.close(log_fd)
            self.streams = (sys.__stdout__, sys.__stderr__)
            sys.__stdout__ = os.fdopen(os.dup(out_fd), "w", encoding="utf-8", errors="replace")
            sys.__stderr__ = os.fdopen(os.dup(err_fd), "w", encoding="utf-8", errors="replace")
            sys.stdout, sys.stderr = sys.__stdout__, sys.__stderr__
        except OSError:
            self.__exit__()
        return self

    def __exit__(self, *exc: object) -> None:
        os.environ.update(getattr(self, "env", {}))
        if self.streams is not None:
            for stream in (sys.__stdout__, sys.__stderr__):
                try:
                    stream.flush()
                    stream.close()
                except (OSError, ValueError):
                    pass
            sys.__stdout__, sys.__stderr__ = self.streams
            sys.stdout, sys.stderr = self.streams
            self.streams = None
        if self.saved:
            out_fd, err_fd = self.saved
            os.dup2(out_fd, 1)
            os.dup2(err_fd, 2)
            os.close(out_fd)
            os.close(err_fd)
            self.saved = []


def cmd_lab(args: Any, settings: Settings) -> int:
    """`rvlab` with no subcommand: open the lab."""
    from rvlab.tui.app import LabApp
    from rvlab.tui.sessions import resumed_session_factory

    if not getattr(args, "resume", None):  # a resumed run checks its own recorded settings
        from rvlab.preflight import PreflightError, check_run

        try:  # bad input is one line and exit 2 before the lab opens, not a dialog after it
            check_run(settings)
        except PreflightError as exc:
            print(f"rvlab: error: {exc}", file=sys.stderr)
            return 2
    # Textual's web driver (rvlab serve) draws through a pipe, not a terminal
    if not sys.stdin.isatty() and not _web_driver():
        print("rvlab: the lab needs a terminal; use `rvlab --auto` for a headless run", file=sys.stderr)
        return 2
    app = LabApp(settings, n_tasks=getattr(args, "tasks", None))
    if getattr(args, "resume", None):
        if not Path(args.resume).expanduser().is_dir():
            print(f"rvlab: error: --resume {args.resume}: no such run directory", file=sys.stderr)
            return 2
        from rvlab.usage import settings_overrides

        app.session_factory = resumed_session_factory(args.resume, app, settings_overrides(args))
    with TerminalGuard(settings.home_dir / "lab-output.log"):
        app.run()  # returns with the terminal restored; the run's teardown may still be going (wait_closed)
        if not app.wait_closed(TEARDOWN_QUIET_S):
            print("rvlab: closing the run: restoring the world and closing its record…", file=sys.stderr, flush=True)
            app.wait_closed(TEARDOWN_WAIT_S)
    if app.last_problem is not None and app.return_code not in (None, 0):
        print(f"rvlab: {app.last_problem.title}: {app.last_problem.message}", file=sys.stderr)
    return int(app.return_code or 0)
