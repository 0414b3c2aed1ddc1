"""The lab: `rvlab` with no subcommand. A Textual app that drives the learning loop with a person as its
approval policy, and only translates between widgets and the loop's events.

Threads: the UI (Textual's), one loop thread (builds the session, then `loop.run()`: it blocks while the
person decides, see `bridge.PersonApproval`), the frame renderer (`render.FrameRenderer`) and short-lived
workers for library calls and control (stop, cancel). Nothing heavy happens before the first paint: the
session (pybullet world, sandbox, library, LLM backend) is built in the loop thread.

LabApp is the message hub; the work is done by collaborators it holds, each handed what it uses and none
importing textual: `runner` (`loop_driver.LoopRunner`: the loop's thread, the session, stopping and closing),
`frames` (`frames.FrameFeed`: the renderer and the newest observation) and `control` (`control.RunControl`:
stopping for a new run, the one teardown). Textual's `on_*` handlers and `action_*` methods stay here, thin:
they translate a message or a key into a call and the screens' updates. `sessions` makes sessions, `launch`
opens the lab from the command line (`cmd_lab`, `TerminalGuard`; it imports this module, never the reverse).
"""

from __future__ import annotations

import asyncio
import time
from pathlib import Path
from typing import Any, Callable

from textual.app import App
from textual.screen import Screen

from rvlab.config import Settings
from rvlab.events import RunStarted, SkillStored
from rvlab.tui import keymap
from rvlab.tui.bridge import WAITING_TEXT, EventPump, PersonApproval
from rvlab.tui.commands import LabCommands
from rvlab.tui.control import NOT_STOPPED_TEXT, RunControl
from rvlab.tui.errors import Problem, describe
from rvlab.tui.frames import FrameFeed
from rvlab.tui.history import RunHistory
from rvlab.tui.loop_driver import STARTING_TEXT, LoopRunner, summary_text
from rvlab.tui.messages import (ApprovalRequested, Deferred, FrameRendered, LoopEnded, LoopEvent, LoopFailed,
                                SessionReady, TokensPending)
from rvlab.tui.screens.lab import LabScreen
from rvlab.tui.screens.runs import RunsScreen
from rvlab.tui.screens.settings import SettingsScreen
from rvlab.tui.screens.skills import SkillsScreen
from rvlab.tui.sessions import SessionFactory, default_session_factory, resumed_session_factory
from rvlab.tui.threads import DaemonExecutor
from rvlab.tui.widgets.world_view import WorldView


class LabApp(App):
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
        self.autostart = autostart
        self.n_tasks = n_tasks
        self.use_renderer = renderer
        self.policy = PersonApproval(lambda request: self.post_message(ApprovalRequested(request)))
        self.log_path = settings.home_dir / "lab.log"
        self.frames = FrameFeed(lambda: self.settings, self.post_message)
        self.runner = LoopRunner(lambda: self.settings, session_factory or default_session_factory, self.policy,
                                 lambda: self.n_tasks, self.post_message, self._new_pump, self.log_path,
                                 lambda text, kind: self.defer(self.lab.set_loop_state, text, kind))
        self.control = RunControl(self.runner, self.frames)
        self.history = RunHistory(live=True)
        self.executing = False
        self.settings_dirty = False
        self.person_changes: dict[str, Any] = {}  # keys the person changed in Settings: what ctrl+w saves
        self.last_problem: Problem | None = None
        self.summary: dict[str, Any] | None = None
        self._loading_timer: Any = None  # _show_loading: the status line's seconds while a model loads
        self.set_keymap(keymap.load_keymap(_keymap_file()))

    # -- what the collaborators hold, under the names the screens use -----------------------------------------

    @property
    def session(self) -> Any:
        return self.runner.session

    @property
    def session_factory(self) -> SessionFactory:
        """How the next session is made (`launch` sets the resumed one before the lab starts)."""
        return self.runner.session_factory

    @session_factory.setter
    def session_factory(self, factory: SessionFactory) -> None:
        self.runner.session_factory = factory

    @property
    def pump(self) -> EventPump:
        return self.runner.pump

    @property
    def loop_running(self) -> bool:
        return self.runner.running

    @loop_running.setter
    def loop_running(self, value: bool) -> None:
        self.runner.running = value

    @property
    def _lab_closing(self) -> bool:
        return self.runner.closing

    @property
    def _loop_thread(self) -> Any:
        return self.runner.thread

    @property
    def renderer(self) -> Any:
        return self.frames.renderer

    @property
    def current_observation(self) -> dict[str, Any] | None:
        return self.frames.current_observation

    @current_observation.setter
    def current_observation(self, observation: dict[str, Any] | None) -> None:
        self.frames.current_observation = observation

    @property
    def observation_for_person(self) -> dict[str, Any]:
        """The world as the lab last saw it, else the scene's initial layout (to check a typed task against)."""
        return self.frames.observation_for_person()

    def show_observation(self, observation: dict[str, Any]) -> None:
        """Show a state the lab learnt from an event rather than a frame (e.g. the world restored)."""
        self.frames.submit(observation)

    # -- plumbing -----------------------------------------------------------------------------------------------

    def defer(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Run `fn(*args, **kwargs)` on the UI thread soon; from any thread, never blocks (see `Deferred`)."""
        self.post_message(Deferred(fn, args, kwargs))

    def on_deferred(self, message: Deferred) -> None:
        message.fn(*message.args, **message.kwargs)

    def _new_pump(self) -> EventPump:
        return EventPump(lambda e: self.post_message(LoopEvent(e)), lambda: self.post_message(TokensPending()),
                         self.frames.submit)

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
        self.lab.show_status("busy", STARTING_TEXT)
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

    # -- the loop's traffic to the screens (posted by `runner` and the event pump) -----------------------------

    def start_run(self) -> None:
        if self.loop_running or self._lab_closing:
            return
        self.summary = None
        self.last_problem = None  # a new run: whatever ended the last one is behind us (set again if this fails)
        self.runner.start()
        self.refresh_bindings()

    def on_session_ready(self, message: SessionReady) -> None:
        self.last_problem = None
        self._broadcast("on_session_ready")
        self.run_worker(self._preload_embeddings, thread=True, exclusive=True, group="embeddings",
                        exit_on_error=False)

    def _preload_embeddings(self) -> None:
        from rvlab.tui.warmup import load_embeddings

        load_embeddings(self.library, self.settings.home_dir, lambda *a: self.defer(self._show_loading, *a),
                        lambda text: self.defer(self.notify, text, title="embeddings", severity="warning"))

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

    # -- frames (`frames`) ----------------------------------------------------------------------------------

    def _start_renderer(self) -> None:
        """Start the frame renderer at the world view's size, once the lab screen has one: on a loaded machine
        the first refresh can come before the lab screen composed its widgets, so then it waits a refresh more."""
        if self._lab_closing or not self.is_running:
            return
        views = self.lab.query(WorldView)
        if not views:
            self.call_after_refresh(self._start_renderer)
            return
        world = views.first()
        self.frames.start(world.size.width, world.size.height)

    def on_frame_rendered(self, message: FrameRendered) -> None:
        if self._installed_screen("lab") is None:
            return
        placeholder = self.frames.shown(message)
        if placeholder:
            self.lab.world.set_placeholder(placeholder)
        self.lab.handle_frame(message.observation, message.strips)

    def on_world_view_resized(self, message: WorldView.Resized) -> None:
        self.frames.resize(message.width, message.rows)

    # -- the person's control over runs (`control`, `runner`) -----------------------------------------------

    def stop_attempt(self) -> None:
        self.runner.control("stop_attempt", self._control_failed)

    def _control_failed(self, exc: BaseException) -> None:
        self.defer(self.show_problem, describe(exc, self.log_path))

    def action_cancel_run(self) -> None:
        """X (next to x, which stops only the attempt): the whole run ends, so ask first, as ctrl+n and ctrl+q do."""
        from rvlab.tui.screens.dialogs import ConfirmModal

        if not self.loop_running or isinstance(self.screen, ConfirmModal):
            return
        self.push_screen(ConfirmModal("Cancel the whole run? The world is restored and the run's record is kept; "
                                      "x stops only the running attempt." + self._edit_note(), yes="Cancel run"),
                         lambda yes: self.cancel_run() if yes else None)

    def cancel_run(self) -> None:
        """End the run now (the person confirmed): withdraw the pending question and cancel the loop."""
        if not self.loop_running:
            return
        self.lab.keep_unsent_edit()  # before the question it answers is withdrawn
        self.policy.cancel()
        self.runner.control("cancel", self._control_failed)
        self.lab.set_loop_state("cancelling the run…", "busy")

    def action_new_run(self) -> None:
        from rvlab.tui.screens.dialogs import ConfirmModal

        if not self.loop_running:
            self._restart(fresh=self.settings_dirty or self.session is None or self.summary is not None)
            return
        self.push_screen(ConfirmModal("Cancel the current run and start a new one?" + self._edit_note(), yes="New run"),
                         lambda yes: self._restart(fresh=True) if yes else None)

    def _edit_note(self) -> str:
        """The sentence a question that drops the run adds when the person's edit has not run."""
        return " Your unsent code edit is kept in the run directory (edits/)." if self.lab.unsent_edit() else ""

    def _restart(self, fresh: bool) -> None:
        self.lab.keep_unsent_edit()
        self.action_show_mode("lab")
        self.lab.set_loop_state("starting a new run…", "busy")
        self.run_worker(lambda: self._restart_worker(fresh), thread=True, exclusive=True, group="restart",
                        exit_on_error=False)

    def _restart_worker(self, fresh: bool) -> None:
        if not self.control.stop_for_restart(fresh):
            self.defer(self.lab.set_loop_state, NOT_STOPPED_TEXT, "error")
            return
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

    async def action_quit(self) -> None:
        """ctrl+q: while a run is going, ask first (as ctrl+n does); ctrl+q again in the question quits."""
        from rvlab.tui.screens.dialogs import ConfirmModal

        if self._lab_closing:
            return
        if self.loop_running and not isinstance(self.screen, ConfirmModal):
            self.push_screen(ConfirmModal("Cancel the current run and quit the lab? The world is restored and "
                                          "the run's record is kept." + self._edit_note(), yes="Quit"),
                             lambda yes: self._close_lab() if yes else None)
            return
        self._close_lab()

    def _close_lab(self) -> None:
        """Quit now: the screen goes at once and the terminal is the person's again; cancelling the loop,
        restoring the world and closing the run record go on in the teardown thread, which `cmd_lab` waits
        for after the terminal is restored (on a loaded machine that took 15 s with the lab still drawn)."""
        if self._lab_closing:
            return
        self.lab.keep_unsent_edit()
        self.runner.mark_closing()
        # a lab closed after an error ended its last run (a session that did not start: an unloadable scene, an
        # unexpected error; or a run an error stopped) is not a success: exit 1, as `rvlab --auto` does
        failed = self.last_problem is not None
        self.control.start_teardown()
        self.exit(return_code=1 if failed else 0)

    def wait_closed(self, timeout: float) -> bool:
        """Wait up to `timeout` seconds for the teardown; True once the loop stopped and the session closed."""
        return self.control.wait_closed(timeout)

    def on_unmount(self) -> None:
        self.runner.mark_closing()
        self.policy.cancel()
        self.pump.close()
        self.control.start_teardown()


def _keymap_file() -> Path:
    from rvlab.config import config_dir

    return config_dir() / "keymap.toml"


__all__ = ["LabApp", "resumed_session_factory"]
