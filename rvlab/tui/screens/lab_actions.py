"""The Lab's side facing the person (`LabActions`, mixed into LabScreen): the actions behind the lab's keys
(approve, edit, regenerate, skip, accept, reject, override, retry, store, stop), the dialogs they open, and the
answer each sends to the pending question through `app.answer(decision)`.

Separate from lab.py because this is the other direction of traffic, person to loop; which of these actions
are valid at each stage is lab.py's (`check_action`), what the loop asks is `lab_events.LabEvents`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from textual.widgets import Button

from rvlab.approval import CodeDecision, ProposalDecision, VerdictDecision
from rvlab.tui.bridge import Request


class LabActions:
    """The person's decisions in the Lab (a mixin: `self` is the LabScreen)."""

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
                self._approve_own(proposal, "you edited and approved the task")

        self.app.push_screen(ProposalModal(self.task_card.proposal or {}, self.app.observation_for_person), done)

    def _approve_own(self, proposal: dict, note: str) -> None:
        """Run the person's task instead of the proposal: shown in the task card and named in the Runs screen's
        live history (which has only the curriculum's proposal until the task finishes)."""
        self.task_card.show(proposal, self.task_id)
        task_id = self.task_id
        if self.app.answer(ProposalDecision("approve", proposal=proposal)):
            history = getattr(self.app, "history", None)
            if history is not None and task_id is not None:
                history.approved(task_id, proposal)
            self.log_view.info(note)
            self.request_done()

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
                origin = CRITIC_ONLY if not proposal.get("checks") else ORIGIN_TEXT.get(
                    str(proposal.get("checks_origin")), "")
                self._approve_own(proposal, "you set your own task" + (f" ({origin})" if origin else ""))

        self.app.push_screen(TaskTextModal(self.derive_context()), done)

    def action_regenerate(self) -> None:
        if self.stage == "proposal":
            self._answer(ProposalDecision("regenerate"), "you asked for another task")
        elif self.stage == "code":
            self.ask_before_dropping_edit("Regenerate", "new code from the planner replaces it", lambda: self._answer(
                CodeDecision("regenerate"), "you asked for new code"))

    def action_skip(self) -> None:
        if self.stage == "proposal":
            self._answer(ProposalDecision("skip"), "you skipped the task")
        elif self.stage == "code":
            self.ask_before_dropping_edit("Skip", "skipping the task drops it", lambda: self._answer(
                CodeDecision("skip"), "you skipped the task"))

    # -- an edit that has not run ---------------------------------------------------------------------------

    def unsent_edit(self) -> str | None:
        """The person's edit of the code under review that the loop has not run (None when there is none):
        what regenerate, skip, cancel, a new run or quitting would otherwise drop without a trace."""
        if self.stage != "code":
            return None
        code = self.code.code
        return code if code != self.generated_code and code.strip() else None

    def keep_unsent_edit(self) -> Path | None:
        """Copy an unsent edit into the run directory's edits/ folder (see `rvlab.tui.edits`) and say where;
        None when there is no edit or it could not be written (then the person is told, not a traceback)."""
        from rvlab.tui.edits import edits_folder, keep_edit

        code = self.unsent_edit()
        if code is None:
            return None
        app: Any = self.app
        folder = edits_folder(getattr(app, "session", None), app.settings.runs_dir / "lab")
        try:
            path = keep_edit(folder, self.task_id, self.attempt, code)
        except OSError as exc:
            app.notify(f"your edit could not be kept in {folder}: {exc}", title="edit not kept", severity="error")
            return None
        self.log_view.info(f"your edit is kept in {path}")
        return path

    def ask_before_dropping_edit(self, verb: str, effect: str, proceed: Callable[[], None]) -> None:
        """Run `proceed` at once when there is no unsent edit; otherwise ask first, and on yes keep a copy of
        the edit and then proceed (the question is dropped if the loop moved on meanwhile)."""
        from rvlab.tui.screens.dialogs import ConfirmModal

        if self.unsent_edit() is None:
            proceed()
            return
        request = self.request

        def done(yes: bool | None) -> None:
            if yes and request is self.request:
                self.keep_unsent_edit()
                proceed()

        self.app.push_screen(ConfirmModal(f"Your edit of the code has not run: {effect}. A copy is kept in the run "
                                          f"directory (edits/).", yes=verb), done)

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

    def action_ask_critic(self) -> None:
        """The LLM critic's opinion of this attempt (by default it is asked only where it decides): the loop
        asks it once, judges again and shows the new verdict for a decision."""
        self._answer(VerdictDecision("ask_critic"), "you asked for the critic's opinion")
        self.verdict.stream("")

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
