"""The lab: `rvlab` with no subcommand. A Textual app that drives the learning loop with a person as its
approval policy, and only translates between widgets and the loop's events.

Threads: the UI (Textual's), one loop worker (builds the session, then `loop.run()`: it blocks while the
person decides, see `bridge.PersonApproval`), the frame renderer (`render.FrameRenderer`) and short-lived
workers for library calls and control (stop, cancel). Nothing heavy happens before the first paint: the
session (pybullet world, sandbox, library, LLM backend) is built in the loop worker.

LabApp is the message hub and owns the state; its jobs are mixed in from one module each: `loop_driver`
(the loop's thread and its messages), `control` (new run, cancel, stop, quit), `frames` (the world's
pictures). `sessions` makes sessions, `launch` opens the lab from the command line (`cmd_lab`,
`TerminalGuard`; it imports this module, never the reverse).
"""

from __future__ import annotations

import asyncio
import threading
from pathlib import Path
from typing import Any, Callable

from textual.app import App
from textual.screen import Screen

from rvlab.config import Settings
from rvlab.tui import keymap
from rvlab.tui.bridge import EventPump, PersonApproval
from rvlab.tui.commands import LabCommands
from rvlab.tui.control import RunControl
from rvlab.tui.errors import Problem
from rvlab.tui.frames import FrameFeed
from rvlab.tui.history import RunHistory
from rvlab.tui.loop_driver import LoopDriver
from rvlab.tui.messages import ApprovalRequested, Deferred, LoopEvent, TokensPending
from rvlab.tui.screens.lab import LabScreen
from rvlab.tui.screens.runs import RunsScreen
from rvlab.tui.screens.settings import SettingsScreen
from rvlab.tui.screens.skills import SkillsScreen
from rvlab.tui.sessions import SessionFactory, default_session_factory, resumed_session_factory
from rvlab.tui.threads import DaemonExecutor


class LabApp(LoopDriver, RunControl, FrameFeed, App):
    CSS_PATH = Path(__file__).with_name("lab.tcss")
    TITLE = "rvlab"
    SUB_TITLE = "robot skill lab"
    BINDINGS = keymap.APP_BINDINGS
    COMMANDS = App.COMMANDS | {LabCommands}
    SCREENS = {"lab": LabScreen, "skills": SkillsScreen, "runs": RunsScreen, "settings": SettingsScreen}
    MODES = {"lab": "lab", "skills": "skills", "runs": "runs", "settings": "settings"}
    DEFAULT_MODE = "lab"

    def __init__(self, settings: Settings, *, session_factory: SessionFactory | None = None, autostart: bool = True,
                 n_tasks: int | None = None, renderer: bool = True) -> None:
        super().__init__()
        self.settings = settings
        self.session_factory = session_factory or default_session_factory
        self.autostart = autostart
        self.n_tasks = n_tasks
        self.use_renderer = renderer
        self.session: Any = None
        self.policy = PersonApproval(lambda request: self.post_message(ApprovalRequested(request)))
        self.pump = self._new_pump()
        self.renderer: Any = None
        self.history = RunHistory(live=True)
        self.current_observation: dict[str, Any] | None = None
        self.loop_running = False
        self.executing = False
        self.settings_dirty = False
        self.person_changes: dict[str, Any] = {}  # keys the person changed in Settings: what ctrl+w saves
        self.last_problem: Problem | None = None
        self.summary: dict[str, Any] | None = None
        self._loop_done = threading.Event()
        self._loop_done.set()
        self._lab_closing = False
        self._session_lock = threading.Lock()  # `session` installed vs the lab closing (control._mark_closing)
        self._teardown: threading.Thread | None = None  # control._start_teardown: stop the loop, close the session
        self._loading_timer: Any = None  # loop_driver._show_loading: the status line's seconds while a model loads
        self.log_path = settings.home_dir / "lab.log"
        self.set_keymap(keymap.load_keymap(_keymap_file()))

    # -- plumbing -----------------------------------------------------------------------------------------------

    def defer(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Run `fn(*args, **kwargs)` on the UI thread soon; from any thread, never blocks (see `Deferred`)."""
        self.post_message(Deferred(fn, args, kwargs))

    def on_deferred(self, message: Deferred) -> None:
        message.fn(*message.args, **message.kwargs)

    def _new_pump(self) -> EventPump:
        return EventPump(lambda e: self.post_message(LoopEvent(e)), lambda: self.post_message(TokensPending()),
                         self._on_frame)

    @property
    def lab(self) -> LabScreen:
        return self.get_screen("lab")  # type: ignore[return-value]

    @property
    def library(self) -> Any:
        return getattr(self.session, "library", None)

    def _broadcast(self, method: str) -> None:
        """Call `method` on every screen that exists and is mounted (screens are made on first visit)."""
        for name in self.SCREENS:
            screen = self._installed_screen(name)
            fn = getattr(screen, method, None)
            if fn is not None:
                fn()

    def _installed_screen(self, name: str) -> Any:
        screen = (self._installed_screens or {}).get(name)
        return screen if isinstance(screen, Screen) and screen.is_mounted else None

    def on_mount(self) -> None:
        # thread workers on daemon threads: a job still running at quit must not hold the process (threads.py)
        asyncio.get_running_loop().set_default_executor(DaemonExecutor())
        self.lab.show_status("busy", "starting: loading the simulator, sandbox and skill library…")
        if self.use_renderer:
            self.call_after_refresh(self._start_renderer)
        if self.autostart:
            self.call_after_refresh(self.start_run)
        else:
            self.lab.set_loop_state("idle: ctrl+n starts a run", "idle")

    def action_help(self) -> None:
        from rvlab.tui.screens.help import HelpScreen

        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen())

    def action_show_mode(self, mode: str) -> None:
        if mode != self.current_mode:
            self.switch_mode(mode)

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "new_run":
            return not self._lab_closing
        return True

    def show_problem(self, problem: Problem, actions: list[tuple[str, str]] | None = None,
                     callback: Callable[[str | None], None] | None = None) -> None:
        from rvlab.tui.screens.dialogs import ProblemModal

        self.push_screen(ProblemModal(problem, actions or [("close", "Close")]), callback)

    def answer(self, decision: Any) -> bool:
        return self.policy.answer(decision)


def _keymap_file() -> Path:
    from rvlab.config import config_dir

    return config_dir() / "keymap.toml"


__all__ = ["LabApp", "resumed_session_factory"]
