"""The lab: `rvlab` with no subcommand. A Textual app that drives the learning loop with a person as its
approval policy, and only translates between widgets and the loop's events.

Threads: the UI (Textual's), one loop worker (builds the session, then `loop.run()`: it blocks while the
person decides, see `bridge.PersonApproval`), the frame renderer (`render.FrameRenderer`) and short-lived
workers for library calls and control (stop, cancel). Nothing heavy happens before the first paint: the
session (pybullet world, sandbox, library, LLM backend) is built in the loop worker.
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path
from typing import Any, Callable

from textual import work
from textual.app import App
from textual.screen import Screen

from rvlab.config import Settings
from rvlab.events import Event, RunStarted, SkillStored
from rvlab.tui import keymap
from rvlab.tui.bridge import WAITING_TEXT, EventPump, PersonApproval
from rvlab.tui.commands import LabCommands
from rvlab.tui.errors import Problem, describe
from rvlab.tui.history import RunHistory
from rvlab.tui.messages import (ApprovalRequested, Deferred, FrameRendered, LoopEnded, LoopEvent, LoopFailed,
                                SessionReady, TokensPending)
from rvlab.tui.screens.lab import LabScreen
from rvlab.tui.screens.runs import RunsScreen
from rvlab.tui.screens.settings import SettingsScreen
from rvlab.tui.screens.skills import SkillsScreen
from rvlab.tui.widgets.world_view import WorldView

SessionFactory = Callable[[Settings, Callable[[Event], None], Any], Any]
SHUTDOWN_WAIT_S = 8.0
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


def resumed_session_factory(run_dir: str, app: "LabApp", overrides: dict[str, Any] | None = None) -> SessionFactory:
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

    def on_mount(self) -> None:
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

    # -- frames -------------------------------------------------------------------------------------------------

    def _start_renderer(self) -> None:
        from rvlab.tui.render import FrameRenderer

        settings = self.settings

        def make() -> Any:
            from rvlab.sim.camera import SceneRenderer
            from rvlab.sim.scene import load_scene
            from rvlab.tui.render import scene_observation

            spec = load_scene(settings.sim.scene, settings.sim.seed)
            renderer = SceneRenderer(spec)
            if self.current_observation is None:
                self.renderer.submit(scene_observation(spec))
            return renderer

        self.renderer = FrameRenderer(make, lambda obs, strips: self.post_message(FrameRendered(obs, strips)))
        world = self.lab.query_one(WorldView)
        self.renderer.set_size(world.size.width, world.size.height)
        self.renderer.start()

    def _on_frame(self, observation: dict[str, Any]) -> None:  # the loop's thread
        renderer = self.renderer
        if renderer is not None:
            renderer.submit(observation)
        else:
            self.post_message(FrameRendered(observation, None))

    @property
    def observation_for_person(self) -> dict[str, Any]:
        """The world as the lab last saw it, else the scene's initial layout (to check a typed task against)."""
        if self.current_observation is not None:
            return self.current_observation
        try:
            from rvlab.sim.scene import load_scene
            from rvlab.tui.render import scene_observation

            return scene_observation(load_scene(self.settings.sim.scene, self.settings.sim.seed))
        except Exception:
            return {}

    def show_observation(self, observation: dict[str, Any]) -> None:
        """Show a state the lab learnt from an event rather than a frame (e.g. the world restored)."""
        self._on_frame(observation)

    def on_frame_rendered(self, message: FrameRendered) -> None:
        if self._installed_screen("lab") is None:
            return
        self.current_observation = message.observation
        if message.strips is None and self.renderer is not None and self.renderer.error:
            self.lab.world.set_placeholder(f"no camera image ({self.renderer.error}); positions on the right")
        self.lab.handle_frame(message.observation, message.strips)

    def on_world_view_resized(self, message: WorldView.Resized) -> None:
        if self.renderer is not None:
            self.renderer.set_size(message.width, message.rows)

    # -- the loop -------------------------------------------------------------------------------------------------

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
                    self.session = self.session_factory(self.settings, self.pump, self.policy)
                except BaseException as exc:
                    self.post_message(LoopFailed(describe(exc, self.log_path), "start"))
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
        """Load torch and the embedding model now, while the person reads the first proposal, and say so."""
        embedder = getattr(self.library, "embedder", None)
        if embedder is None or getattr(embedder, "loaded", True):
            return
        self.defer(self.lab.set_note, "loading embedding model…")
        try:
            embedder.load()
        except Exception as exc:
            self.defer(self.lab.set_note, "")
            self.defer(self.notify, f"the embedding model did not load ({exc}); skill search will fail until it "
                       "does", title="embeddings", severity="warning")
            return
        self.defer(self.lab.set_note, "")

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

    def _installed_screen(self, name: str) -> Any:
        screen = (self._installed_screens or {}).get(name)
        return screen if isinstance(screen, Screen) and screen.is_mounted else None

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

    def show_problem(self, problem: Problem, actions: list[tuple[str, str]] | None = None,
                     callback: Callable[[str | None], None] | None = None) -> None:
        from rvlab.tui.screens.dialogs import ProblemModal

        self.push_screen(ProblemModal(problem, actions or [("close", "Close")]), callback)

    # -- the person's commands ---------------------------------------------------------------------------------

    def answer(self, decision: Any) -> bool:
        return self.policy.answer(decision)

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
        if not self.loop_running:
            return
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

        self.push_screen(ConfirmModal("Cancel the current run and start a new one?", yes="New run"), done)

    def _restart(self, fresh: bool) -> None:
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

    def _close_session(self) -> None:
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
                                          "the run's record is kept.", yes="Quit"), done)
            return
        self._close_lab()

    def _close_lab(self) -> None:
        if self._lab_closing:
            return
        self._lab_closing = True
        self.lab.set_loop_state("closing: cancelling the run and restoring the world…", "busy")
        self._quit_worker()

    def _quit_worker(self) -> None:
        # a lab closed after an error ended its last run (a session that did not start: an unloadable scene, an
        # unexpected error; or a run an error stopped) is not a success: exit 1, as `rvlab --auto` does
        failed = self.last_problem is not None

        def run() -> None:
            self._shutdown_lab()
            self.defer(self.exit, return_code=1 if failed else 0)

        threading.Thread(target=run, name="rvlab-quit", daemon=True).start()

    def _shutdown_lab(self) -> None:
        self._lab_closing = True
        self._stop_loop(SHUTDOWN_WAIT_S)
        self._close_session()
        if self.renderer is not None:
            self.renderer.stop()

    def on_unmount(self) -> None:
        self._lab_closing = True
        self.policy.cancel()
        self.pump.close()
        threading.Thread(target=self._shutdown_lab, name="rvlab-shutdown", daemon=True).start()


def _keymap_file() -> Path:
    from rvlab.config import config_dir

    return config_dir() / "keymap.toml"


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
        from pathlib import Path

        if not Path(args.resume).expanduser().is_dir():
            print(f"rvlab: error: --resume {args.resume}: no such run directory", file=sys.stderr)
            return 2
        from rvlab.cli import settings_overrides

        app.session_factory = resumed_session_factory(args.resume, app, settings_overrides(args))
    with TerminalGuard(settings.home_dir / "lab-output.log"):
        app.run()
    if app.last_problem is not None and app.return_code not in (None, 0):
        print(f"rvlab: {app.last_problem.title}: {app.last_problem.message}", file=sys.stderr)
    return int(app.return_code or 0)


__all__ = ["LabApp", "cmd_lab"]
