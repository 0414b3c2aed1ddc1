"""The Lab: the current task, the code, the live world, the log and the verdict, and the person's decisions.

Thin: the app feeds it the loop's events (`handle_event`), questions (`handle_request`), streamed tokens and
rendered frames; its actions answer the pending question through `app.answer(decision)`.
"""

from __future__ import annotations

from typing import Any

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Button, Footer

from rvlab.approval import CodeDecision, ProposalDecision, VerdictDecision
from rvlab.events import (CodeReady, DecompositionReady, Event, ExecutionFinished, ExecutionStarted, LLMCalled,
                          LogLine, Notice, ProposalReady, ReflectionReady, RunFinished, RunStarted, SkillStored,
                          StateChanged, TaskFinished, VerdictReady)
from rvlab.tui import keymap
from rvlab.tui.bridge import WAITING_TEXT, Request
from rvlab.tui.errors import sandbox_problem
from rvlab.tui.history import task_number
from rvlab.tui.widgets.code_editor import CodePanel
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


class LabScreen(Screen):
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
        yield Footer()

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

    # -- the loop's side --------------------------------------------------------------------------------------

    def handle_request(self, request: Request) -> None:
        self.request = request
        self.task_id = request.task_id
        if request.attempt:
            self.attempt = request.attempt
        p = request.payload
        if request.kind == "proposal":
            self.task_card.show(p["proposal"], request.task_id)
        elif request.kind == "code":
            self._code_request(request)
        elif request.kind == "verdict":
            self.verdict.show(p["verdict"])
        elif request.kind == "store":
            self._open_store(request)
        self._show_state()
        self.refresh_bindings()

    def _code_request(self, request: Request) -> None:
        """Generated code to review, or the person's own edit back from the loop's validation: then the
        edit stays in the editor, which opens at the line of the problem; it is never replaced by new code
        unless the person asks (g), and ctrl+o goes back to the planner's code."""
        code, problems = request.payload.get("code", ""), list(request.payload.get("problems") or [])
        refused = self.sent_edit is not None and code == self.sent_edit and bool(problems)
        self.sent_edit = None
        if not refused:
            self.generated_code, self.refused_edit = code, None
            if code != self.code.code:
                self.code.set_code(code, request.attempt, problems)
            else:
                self.code.set_problems(problems)
            self.code.editable = True
            return
        self.refused_edit = code
        self.code.editable = True
        line = self.code.point_at_problem(problems)
        self.log_view.warning("your edited code was not run" + (f" (the problem is at line {line})" if line else "")
                              + ": fix it and ctrl+r, or ctrl+o drops your edit, g regenerates, s skips")

    def request_done(self) -> None:
        if self.focused is not None and self.focused.id == "editor":
            self.set_focus(None)
        self.code.editable = False
        self.request = None
        self._show_state()
        self.refresh_bindings()

    def handle_tokens(self, runs: list[tuple[str, str]]) -> None:
        for role, text in runs:
            if role == "planner":
                self.code.stream(text, self.attempt)
            elif role == "curriculum":
                self.task_card.stream(text)
            elif role == "critic":
                self.verdict.stream(text)

    def handle_frame(self, observation: dict[str, Any], strips: Any) -> None:
        if strips is not None:
            self.world.set_strips(strips)
        self.objects.update_observation(observation)

    def handle_event(self, event: Event) -> None:
        log = self.log_view
        if isinstance(event, RunStarted):
            self.context = f"{event.backend} · {event.scene} · run {event.run_id}"
            log.info(f"run {event.run_id} started: backend {event.backend}, scene {event.scene}, models "
                     + ", ".join(f"{k}={v}" for k, v in sorted(event.models.items())))
        elif isinstance(event, StateChanged):
            if event.attempt:
                self.attempt = event.attempt
            text = event.state.replace("_", " ") + (f": {event.detail}" if event.detail else "")
            self.set_loop_state(text)
            return
        elif isinstance(event, ProposalReady):
            self.task_id, self.attempt = event.task_id, 0
            self.task_card.show(event.proposal, event.task_id)
            self.verdict.clear()
            self.code.reset()
            log.info(f"task {task_number(event.task_id)} proposed: {event.proposal.get('name', '?')}")
        elif isinstance(event, DecompositionReady):
            self.task_card.show_decomposition(event.decomposition, event.task_id)
            goals = event.decomposition.get("subgoals") or []
            log.info(f"task {task_number(event.task_id)} decomposed into {len(goals)} sub-goal(s)")
        elif isinstance(event, LLMCalled):
            log.info(f"{event.role}: {event.model} ({event.backend}) {event.prompt_tokens}+{event.completion_tokens} "
                     f"tokens, {event.latency_s:.1f} s")
        elif isinstance(event, CodeReady):
            self.attempt = event.attempt or self.attempt
            if self.sent_edit is not None and event.code == self.sent_edit:
                self.code.set_problems(event.problems)  # the person's edit, validated: keep the editor as it is
            else:
                self.code.set_code(event.code, event.attempt, event.problems)
            for p in event.problems:
                log.warning(p)
        elif isinstance(event, ExecutionStarted):
            self.executing = True
            self.attempt = event.attempt or self.attempt
            self.query_one("#stop", Button).disabled = False
            self.verdict.clear()
            log.info(f"running {event.skill_name} (attempt {event.attempt})")
        elif isinstance(event, LogLine):
            log.robot(event.text)
        elif isinstance(event, ExecutionFinished):
            self._execution_finished(event.result)
        elif isinstance(event, VerdictReady):
            self.verdict.show(event.verdict)
            v = event.verdict
            (log.success if v.get("success") else log.error)(
                f"verdict: {'success' if v.get('success') else 'failure'}" + (f" ({v['reason']})" if v.get("reason")
                                                                              else ""))
        elif isinstance(event, ReflectionReady):
            r = event.reflection
            log.info(f"reflection: {r.get('root_cause') or r.get('analysis') or ''}")
            for fix in r.get("suggested_fixes") or []:
                log.info(f"  fix: {fix}")
        elif isinstance(event, SkillStored):
            log.success(f"stored skill {event.name}@{event.version}")
            self.app.notify(f"stored {event.name}@{event.version} in the library", title="skill stored")
        elif isinstance(event, TaskFinished):
            s = event.summary
            ok = s.get("success")
            ended = s.get("ended") or s.get("status")
            (log.success if ok else log.warning)(f"task {task_number(event.task_id)} {s.get('name') or ''} finished: "
                                                 f"{'success' if ok else 'no success'}"
                                                 + (f" ({ended})" if ended and ended != "success" else "")
                                                 + (f", stored {s['skill']}" if s.get("skill") else ""))
        elif isinstance(event, RunFinished):
            s = event.summary
            keys = ("success_rate", "first_attempt_rate", "tokens_total", "llm_calls", "exec_wall_s", "wall_s")
            log.info("run finished: " + ", ".join(f"{k.replace('_', ' ')} {s[k]}" for k in keys if k in s))
        elif isinstance(event, Notice):
            {"error": log.error, "warning": log.warning}.get(event.level, log.info)(event.text)
        self._show_state()
        self.refresh_bindings()

    def _execution_finished(self, result: dict[str, Any]) -> None:
        log = self.log_view
        self.executing = False
        self.last_result = result
        self.query_one("#stop", Button).disabled = True
        ended = str(result.get("ended", ""))
        error = result.get("error")
        if result.get("ok") or ended == "returned":
            log.success(f"skill returned {result.get('returned')!r} after {result.get('sim_time_s', 0):.1f} s "
                        f"simulated, {result.get('wall_time_s', 0):.1f} s wall")
        else:
            where = ""
            if isinstance(error, dict):
                where = f" at line {error['line']}" if error.get("line") else ""
                log.error(f"{ended}: {error.get('type', 'error')}{where}: {error.get('message', '')}")
            else:
                log.error(f"skill ended: {ended}")
        problem = sandbox_problem(result)
        if problem is not None:
            self.app.notify(f"{problem.message}\nfix: {problem.fix}" if problem.fix else problem.message,
                            title=problem.title, severity="information" if ended == "stopped" else "warning",
                            timeout=8)
        if ended not in ("returned", "") and isinstance(result.get("pre"), dict):
            self.app.show_observation(result["pre"])  # the world was restored to this
            log.info("world restored to the state before the attempt")
        elif isinstance(result.get("post"), dict):
            self.app.show_observation(result["post"])

    # -- the person's side ---------------------------------------------------------------------------------------

    def _answer(self, decision: Any, note: str) -> None:
        if self.app.answer(decision):
            self.log_view.info(note)
            self.request_done()

    def action_approve_proposal(self) -> None:
        self._answer(ProposalDecision("approve"), "you approved the task")

    def action_edit_proposal(self) -> None:
        from rvlab.tui.screens.proposal_edit import ProposalModal

        request = self.request

        def done(proposal: dict | None) -> None:
            if proposal is not None and request is self.request:
                self.task_card.show(proposal, self.task_id)
                self._answer(ProposalDecision("approve", proposal=proposal), "you edited and approved the task")

        self.app.push_screen(ProposalModal(self.task_card.proposal or {}, self.app.observation_for_person), done)

    def derive_context(self) -> Any:
        """What turning typed text into checks needs: the world as the lab sees it, the tasks already done,
        and the session's LLM backend and settings (none before the session is built: critic-only then)."""
        from rvlab.tui.derive import DeriveContext

        app: Any = self.app
        session = getattr(app, "session", None)
        memory = getattr(getattr(session, "loop", None), "memory", None)
        return DeriveContext(app.observation_for_person, [str(c) for c in getattr(memory, "completed", None) or []],
                             llm=getattr(session, "llm", None),
                             settings=getattr(session, "settings", None) or app.settings,
                             library=getattr(session, "library", None))

    def action_own_task(self) -> None:
        from rvlab.tui.checks_text import CRITIC_ONLY, ORIGIN_TEXT
        from rvlab.tui.screens.proposal_edit import TaskTextModal

        request = self.request

        def done(proposal: dict | None) -> None:
            if proposal is not None and request is self.request:
                self.task_card.show(proposal, self.task_id)
                origin = CRITIC_ONLY if not proposal.get("checks") else ORIGIN_TEXT.get(
                    str(proposal.get("checks_origin")), "")
                self._answer(ProposalDecision("approve", proposal=proposal),
                             "you set your own task" + (f" ({origin})" if origin else ""))

        self.app.push_screen(TaskTextModal(self.derive_context()), done)

    def action_regenerate(self) -> None:
        if self.stage == "proposal":
            self._answer(ProposalDecision("regenerate"), "you asked for another task")
        elif self.stage == "code":
            self._answer(CodeDecision("regenerate"), "you asked for new code")

    def action_skip(self) -> None:
        if self.stage == "proposal":
            self._answer(ProposalDecision("skip"), "you skipped the task")
        elif self.stage == "code":
            self._answer(CodeDecision("skip"), "you skipped the task")

    def action_approve_code(self) -> None:
        code = self.code.code
        if self.refused_edit is not None and code == self.refused_edit:
            self.app.notify("your edit still has the problem shown under the code: fix it, or ctrl+o drops your "
                            "edit, g regenerates, s skips", title="not run", severity="warning")
            self.code.point_at_problem(self.request.payload.get("problems") or [] if self.request else [])
            return
        edited = code != self.generated_code
        self.code.mark_ran(code)
        self.sent_edit, self.refused_edit = (code if edited else None), None
        self._answer(CodeDecision("approve", code=code if edited else None),
                     "you edited the code and ran it" if edited else "you approved the code")

    def action_drop_edit(self) -> None:
        """Abandon the person's edit: the planner's code of this attempt is back in the editor."""
        if self.code.code == self.generated_code:
            return
        self.refused_edit = None
        self.code.set_code(self.generated_code, self.attempt, [])
        self.log_view.info("you dropped your edit: the planner's code is back")
        self._show_state()

    def action_run_code(self) -> None:
        self.action_approve_code()

    def action_edit_code(self) -> None:
        self.code.show_diff(False)
        self.code.editor.start_editing()

    def action_diff(self) -> None:
        self.code.show_diff(not self.code.diffing)
        self.refresh_bindings()

    def action_stop(self) -> None:
        if self.executing:
            self.app.stop_attempt()
            self.log_view.warning("stopping the attempt…")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "stop":
            event.stop()
            self.action_stop()

    def action_cancel_run(self) -> None:
        self.app.action_cancel_run()

    def action_accept(self) -> None:
        self._answer(VerdictDecision("accept"), "you accepted the verdict")

    def action_reject(self) -> None:
        self._answer(VerdictDecision("reject"), "you rejected the attempt")

    def action_retry(self) -> None:
        self._answer(VerdictDecision("retry"), "you asked for a retry with reflection")

    def action_override(self) -> None:
        from rvlab.tui.screens.override import OverrideModal

        request = self.request
        current = bool((self.verdict.verdict or {}).get("success"))

        def done(decision: VerdictDecision | None) -> None:
            if decision is not None and request is self.request:
                self.verdict.mark(f"overridden: {'success' if decision.success else 'failure'}")
                self._answer(decision, f"you overrode the verdict: {'success' if decision.success else 'failure'}"
                             + (f" ({decision.note})" if decision.note else ""))

        self.app.push_screen(OverrideModal(current), done)

    def action_store_skill(self) -> None:
        """Accept (or, when the verdict says failure, override to success) so the loop asks to store."""
        if (self.verdict.verdict or {}).get("success"):
            self._answer(VerdictDecision("accept"), "you accepted the verdict, to store the skill")
        else:
            self.verdict.mark("overridden: success")
            self._answer(VerdictDecision("override", success=True, note="stored by the person"),
                         "you overrode the verdict to success, to store the skill")

    def on_screen_resume(self) -> None:
        request = self.request
        if request is not None and request.kind == "store" and not request.done and self.app.screen is self:
            self._open_store(request)

    def _open_store(self, request: Request) -> None:
        from rvlab.tui.screens.store import StoreModal

        if self.app.current_mode != "lab" or self.app.screen is not self:
            return  # opened when the lab is shown again (on_screen_resume), not over another screen

        def done(decision: Any) -> None:
            if request is self.request:
                self._answer(decision, "you stored the skill" if decision.action == "store" else
                             "you chose not to store the skill")

        p = request.payload
        self.app.push_screen(StoreModal(p.get("name", ""), p.get("description", ""), p.get("tags")), done)
