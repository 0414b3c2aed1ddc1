"""The Lab: the current task, the code, the live world, the log and the verdict, and the person's decisions.

Thin: the app feeds it the loop's events (`handle_event`), questions (`handle_request`), streamed tokens and
rendered frames; its actions answer the pending question through `app.answer(decision)`.

This module is the screen itself: its panels and state, which keys are valid at each stage (`check_action`),
and the status line. The two directions of traffic are mixed in from one module each: `lab_events` (what the
loop tells the lab) and `lab_actions` (what the person answers).
"""

from __future__ import annotations

from typing import Any

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Button, Footer

from rvlab.tui import keymap
from rvlab.tui.bridge import WAITING_TEXT, Request
from rvlab.tui.history import task_number
from rvlab.tui.screens.lab_actions import LabActions
from rvlab.tui.screens.lab_events import LabEvents
from rvlab.tui.widgets.code_editor import CodePanel
from rvlab.tui.widgets.footer import LabFooter
from rvlab.tui.widgets.object_table import ObjectTable
from rvlab.tui.widgets.robot_log import RobotLog
from rvlab.tui.widgets.status_bar import LoopStatus
from rvlab.tui.widgets.task_card import TaskCard
from rvlab.tui.widgets.verdict_panel import VerdictPanel
from rvlab.tui.widgets.world_view import WorldView

STAGE_ACTIONS: dict[str, set[str]] = {
    "approve_proposal": {"proposal"}, "edit_proposal": {"proposal"}, "own_task": {"proposal"},
    "approve_code": {"code"}, "run_code": {"code"}, "edit_code": {"code"},
    "regenerate": {"proposal", "code"}, "skip": {"proposal", "code"},
    "accept": {"verdict"}, "reject": {"verdict"}, "override": {"verdict"}, "retry": {"verdict"},
    "store_skill": {"verdict"},
}
TYPING_SAFE = {"run_code", "stop", "drop_edit"}  # actions whose keys still work while typing in the editor

HINTS = {
    "proposal": "a approve · e edit · g regenerate · s skip · t type your own",
    "code": "a approve & run · e edit (esc leaves, ctrl+r runs) · d diff · g regenerate · s skip",
    "verdict": "a accept · j reject · o override · r retry with reflection · v store",
    "store": "edit the name and description, ctrl+s to store, esc to skip",
}
FIX_HINT = ("fix your edit (the editor is at the problem) · ctrl+r runs · ctrl+o drops your edit · g regenerate · "
            "s skip")


class LabScreen(LabEvents, LabActions, Screen):
    BINDINGS = keymap.LAB_BINDINGS
    AUTO_FOCUS = None  # keys are the lab's until the person chooses to edit (e)

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.request: Request | None = None
        self.executing = False
        self.loop_state = "starting"
        self.task_id: int | None = None  # the loop's id (from 0); shown as task_number
        self.attempt = 0
        self.context = ""
        self.last_result: dict[str, Any] | None = None
        self.generated_code = ""  # the planner's code of the attempt under review (what "drop edit" restores)
        self.sent_edit: str | None = None  # the person's edit, sent to the loop and not yet validated
        self.refused_edit: str | None = None  # the edit the loop's validation refused, back with the person
        self.refusal_at: tuple[int, int] | None = None  # (task, attempt) whose edit the loop just refused
        self.note = ""  # background work the person should know about ("loading embedding model…")

    def compose(self) -> ComposeResult:
        yield LoopStatus(id="status")
        with Horizontal(id="lab-main"):
            with Vertical(id="lab-left"):
                yield TaskCard(id="task")
                yield CodePanel(id="code")
            with Vertical(id="lab-right"):
                with Horizontal(id="world-row"):
                    yield WorldView(id="world")
                    with Vertical(id="world-side"):
                        yield ObjectTable(id="objects")
                        yield Button("■ stop (x)", id="stop", variant="error", disabled=True, compact=True)
                yield RobotLog(id="log")
                yield VerdictPanel(id="verdict")
        yield LabFooter()

    # -- quick access --------------------------------------------------------------------------------------

    @property
    def status(self) -> LoopStatus:
        return self.query_one(LoopStatus)

    @property
    def task_card(self) -> TaskCard:
        return self.query_one(TaskCard)

    @property
    def code(self) -> CodePanel:
        return self.query_one(CodePanel)

    @property
    def world(self) -> WorldView:
        return self.query_one(WorldView)

    @property
    def objects(self) -> ObjectTable:
        return self.query_one(ObjectTable)

    @property
    def log_view(self) -> RobotLog:
        return self.query_one(RobotLog)

    @property
    def verdict(self) -> VerdictPanel:
        return self.query_one(VerdictPanel)

    @property
    def stage(self) -> str:
        return self.request.kind if self.request is not None and not self.request.done else ""

    # -- bindings valid now -------------------------------------------------------------------------------

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        editing = self.focused is not None and self.focused.id == "editor" and self.code.editable
        if editing and action not in TYPING_SAFE:
            return False
        if action in STAGE_ACTIONS:
            return self.stage in STAGE_ACTIONS[action]
        if action == "drop_edit":
            return self.stage == "code" and self.code.code != self.generated_code
        if action == "diff":
            return self.stage == "code" or self.code.has_previous
        if action == "stop":
            return self.executing
        if action == "cancel_run":
            return bool(getattr(self.app, "loop_running", False))
        if action == "ask_critic":  # the critic's opinion of a judged attempt it was not asked about
            verdict = self.verdict.verdict or {}
            return self.stage == "verdict" and bool(verdict) and verdict.get("critic") is None \
                and self.verdict.ended != "stopped"
        return True

    def refresh_bindings(self) -> None:
        """Also redraw the footer when the terminal window is not focused (Textual's footer waits for focus,
        but the loop changes what is valid without a key press, and tmux panes never report focus; under
        `rvlab serve` Textual's web driver starts the app blurred, until the first key or click in the page).

        The recompose must run in the footer's own context, as Textual's own footer refresh does (its signal
        posts to the footer): `footer.call_after_refresh` called from here would run `Footer.compose` with
        this screen as the active message pump, and its `data_bind(compact=Footer.compact)` then raises
        ReactiveError ("Footer is not defined on LabScreen"), which closed the whole lab."""
        super().refresh_bindings()
        if self.is_mounted and not self.app.app_focus:
            for footer in self.query(Footer):
                footer.call_next(footer.call_after_refresh, footer.recompose)

    NARROW_BELOW = 120
    """Columns under which the object table gives its room to the world view (an 80-column terminal)."""

    def on_resize(self, event: Any) -> None:
        self.set_class(event.size.width < self.NARROW_BELOW, "-narrow")

    def on_descendant_focus(self) -> None:
        self.refresh_bindings()

    def on_descendant_blur(self) -> None:
        self.refresh_bindings()

    def valid_actions(self) -> list[tuple[str, str, str]]:
        """(action, description, key) of the lab's bindings valid now (for the command palette)."""
        out, seen = [], set()
        for binding in self.BINDINGS:
            if binding.action in seen or not self.check_action(binding.action, ()):
                continue
            seen.add(binding.action)
            out.append((binding.action, binding.description, binding.key))
        return out

    # -- status ---------------------------------------------------------------------------------------------

    def _context_text(self) -> str:
        parts = []
        if self.task_id is not None:
            parts.append(f"task {task_number(self.task_id)}")
        if self.attempt:
            parts.append(f"attempt {self.attempt}")
        if self.note:
            parts.append(self.note)
        if self.context:
            parts.append(self.context)
        return " · ".join(parts)

    def set_note(self, note: str) -> None:
        self.note = note
        self.status.context = self._context_text()

    def show_status(self, mode: str, text: str) -> None:
        self.status.set(mode, text, self._context_text())

    def _show_state(self) -> None:
        self.set_class(self.stage == "proposal", "-task-review")
        if self.stage == "code" and self.refused_edit is not None:
            self.show_status("waiting", f"your edited code did not validate  —  {FIX_HINT}")
        elif self.stage:
            self.show_status("waiting", f"{WAITING_TEXT[self.stage]}  —  {HINTS[self.stage]}")
        elif self.executing:
            self.show_status("running", "running the skill in the sandbox  —  x stops it and restores the world")
        else:
            self.show_status("busy" if self.app_loop_running else "idle", self.loop_state)

    @property
    def app_loop_running(self) -> bool:
        return bool(getattr(self.app, "loop_running", False))

    def set_loop_state(self, text: str, mode: str | None = None) -> None:
        self.loop_state = text
        if mode is not None and not self.stage:
            self.show_status(mode, text)
        else:
            self._show_state()
        self.refresh_bindings()
