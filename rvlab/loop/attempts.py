"""From an approved task to code that may run, attempt after attempt: retrieval (library search plus the
task's required skills), sub-goals, the planner, and the review of its code (a person's edit is validated
and asked about again until it may run or is abandoned). Each approved code goes on to `judging`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

from rvlab import events as ev
from rvlab.agents.curriculum import TaskProposal
from rvlab.agents.reflection import format_feedback
from rvlab.library.required import RequiredSkills, resolve_required
from rvlab.loop.direct_reuse import ReusePlan, build_reuse
from rvlab.loop.judging import JudgingSteps
from rvlab.loop.run_state import TaskStats

if TYPE_CHECKING:
    from rvlab.agents.planner import PlannedSkill


class AttemptSteps(JudgingSteps):
    def _retrieve(self, proposal: TaskProposal) -> tuple[list[Any], RequiredSkills]:
        """The skills shown to the planner (search hits, then the required skills' stand-ins) and how the
        required skills resolved."""
        self._state("retrieving", f"searching the library for skills (top {self.settings.loop.top_k})")
        found: list[Any] = []
        seen: set[str] = set()
        try:
            hits = self.library.search(proposal.description, k=self.settings.loop.top_k)
        except Exception as exc:
            self.emit(ev.Notice(self._task_id, 0, "warning", f"library search failed: {exc}"))
            hits = []
        required = resolve_required(self.library, proposal.required_skills)
        if required.describe():
            self.emit(ev.Notice(self._task_id, 0, "warning" if required.unresolved else "info",
                                f"required skills: {required.describe()}"))
        names = [h.name for h in hits] + [n for n in required.skills() if n not in {h.name for h in hits}]
        for name in names:
            if name in seen:
                continue
            try:
                found.append(self.library.get(name))
                seen.add(name)
            except Exception:
                continue
        return found, required

    def _attempts(self, proposal: TaskProposal, stats: TaskStats, first_attempt: int = 1,
                  feedback: list[str] | None = None) -> None:
        skills, required = self._retrieve(proposal)
        known = self.library.names()
        callable_skills = self.library.list()  # every skill's keywords, for validation (shown or not)
        decomposition = self._decompose(proposal, skills, callable_skills)
        stats.required_unresolved = list(required.unresolved)
        shown = {s.name for s in skills}
        for name in decomposition.shown_skills():  # a learned skill a sub-goal calls is shown, retrieved or not
            if name not in shown:
                skills.extend(s for s in callable_skills if s.name == name)
        feedback = [] if feedback is None else feedback
        retries = self.settings.loop.retries
        # Direct reuse (rvlab.loop.direct_reuse): tried first, with no planner call, and on top of the planner's
        # retries, so a task it does not solve still gets every planned attempt (no task lost to direct reuse).
        reuse = self._reuse_plan(decomposition, callable_skills) if first_attempt == 1 and not feedback else None
        last = retries + (1 if reuse is not None else 0)
        attempt = first_attempt - 1
        while attempt < last:
            attempt += 1
            self._attempt = attempt
            stats.attempts = attempt
            self._check_cancel()
            if self.settings.loop.scene_reset == "per_attempt":
                self.world.reset()
            self._frame()
            obs = self.world.observation()
            if reuse is not None:
                direct, reuse = reuse, None
                outcome = self._direct_attempt(direct, proposal, obs, skills, known, callable_skills, decomposition,
                                               stats, feedback, attempt, last)
                if outcome == "done":
                    return
                if outcome == "plan":  # not tried (refused, or a person asked for a planned attempt)
                    attempt, last = attempt - 1, last - 1
                continue
            self._state("generating", f"attempt {attempt} of {last}: writing the skill")
            plan = self.planner.plan(proposal, obs, skills, feedback, known_skills=known,
                                     callable_skills=callable_skills, decomposition=decomposition,
                                     on_token=self._token("planner"))
            self._called(stats, plan.call)
            planned = plan.skill
            for mend in plan.mends:
                self.emit(ev.Notice(self._task_id, attempt, "info", f"mended: {mend}"))
            self.emit(ev.CodeReady(self._task_id, attempt, planned.code, list(planned.problems)))
            self.record.planned_code(self._task_id, attempt, planned.code)
            action, code, planned = self._review_code(
                attempt, planned, lambda text: self.planner.validate(text, proposal, obs, skills, known,
                                                                     callable_skills=callable_skills,
                                                                     decomposition=decomposition))
            if action == "skip":
                stats.ended = "skipped"
                return
            if action == "regenerate":
                attempt -= 1
                continue
            if planned.problems:
                feedback.append(format_feedback(attempt, problems=planned.problems))
                stats.ended, stats.failure = "invalid_code", f"code refused before running: {planned.problems[0]}"
                continue
            if self._execute_and_judge(proposal, planned, code, stats, feedback, attempt, last):
                return

    def _reuse_plan(self, decomposition: Any, library: list[Any]) -> ReusePlan | None:
        """The direct-reuse attempt for this task when `loop.reuse = direct` and verified library skills cover
        every sub-goal; None otherwise."""
        if self.settings.loop.reuse != "direct":
            return None
        return build_reuse(decomposition, library)

    def _direct_attempt(self, reuse: ReusePlan, proposal: TaskProposal, obs: dict[str, Any], skills: list[Any],
                        known: list[str], callable_skills: list[Any], decomposition: Any, stats: TaskStats,
                        feedback: list[str], attempt: int, last: int) -> str:
        """One attempt whose code rvlab wrote from the covering calls: validated like any code, shown (a person
        may approve, edit, skip, or regenerate: ask for a planned attempt instead), run and judged. Returns
        "done" (the task is finished), "failed" (its failure is in `feedback`) or "plan" (not run)."""
        self._state("generating", f"attempt {attempt} of {last}: reusing {reuse.reused} directly (no planner call)")

        def validate(text: str) -> PlannedSkill:
            return self.planner.validate(text, proposal, obs, skills, known, callable_skills=callable_skills,
                                         decomposition=decomposition)

        planned = validate(reuse.code)
        if planned.problems:  # the same validation as a planned attempt: refused, the planner writes the code
            self.emit(ev.Notice(self._task_id, attempt, "warning", f"direct reuse of {reuse.reused} not tried: "
                                f"{planned.problems[0]}"))
            return "plan"
        stats.reused = reuse.reused
        self.emit(ev.CodeReady(self._task_id, attempt, planned.code, [], reused=reuse.reused))
        self.record.planned_code(self._task_id, attempt, planned.code)
        action, code, planned = self._review_code(attempt, planned, validate, f"reused, not planned: {reuse.reused}; "
                                                  "approve, edit, or regenerate for a planned attempt instead")
        if action == "skip":
            stats.ended = "skipped"
            return "done"
        if action == "regenerate":
            stats.reused = ""
            self.emit(ev.Notice(self._task_id, attempt, "info", "a planned attempt instead of direct reuse"))
            return "plan"
        if planned.problems:  # a person's edit refused again and approved as it is
            feedback.append(format_feedback(attempt, problems=planned.problems))
            stats.ended, stats.failure = "invalid_code", f"code refused before running: {planned.problems[0]}"
            return "failed"
        done = self._execute_and_judge(proposal, planned, code, stats, feedback, attempt, last, reuse=reuse)
        return "done" if done else "failed"

    def _review_code(self, attempt: int, generated: PlannedSkill, validate: Callable[[str], PlannedSkill],
                     ask: str = "approve, edit or regenerate the code") -> tuple[str, str, PlannedSkill]:
        """Ask the policy about the code: (action, code to run, its validation). A person's edit is never
        thrown away for the planner's next attempt: an edit that does not validate goes back to them with its
        problems (each names its line) until they fix it, abandon it (regenerate, skip, stop) or approve the
        same text again (then it is refused like generated code with problems, so any policy terminates)."""
        self._state("awaiting_code", ask)
        code, planned = generated.code, generated
        decision = self.policy.review_code(self._task_id, attempt, code, list(planned.problems))
        while True:
            if decision.action == "stop":
                self._stop_requested()
            if decision.action in ("skip", "regenerate"):
                return decision.action, code, planned
            if decision.code is None or decision.code == generated.code:
                return "approve", generated.code, generated
            if decision.code == code and planned is not generated:  # the same refused edit, approved again
                return "approve", code, planned
            code, planned = decision.code, validate(decision.code)
            self.emit(ev.CodeReady(self._task_id, attempt, code, list(planned.problems)))
            if not planned.problems:
                break
            # the problems travel with the CodeReady above: said once, not again in the notice
            self.emit(ev.Notice(self._task_id, attempt, "warning", "your edited code was not run (its problems "
                                "are shown with it); fix it, or regenerate or skip"))
            self._state("awaiting_code", "fix the edited code, or regenerate or skip")
            decision = self.policy.review_code(self._task_id, attempt, code, list(planned.problems))
        # The record keeps both: code.py is what ran, generated.py what the planner wrote.
        self.emit(ev.Notice(self._task_id, attempt, "info", "the code was edited before running"))
        self.record.edited_code(self._task_id, attempt, generated.code, code)
        return "approve", code, planned

    def _decompose(self, proposal: TaskProposal, shown: list[Any], library: list[Any]) -> Any:
        """The task's sub-goals (rvlab.agents.decompose) for the planner; shown and recorded (the recorder
        writes decomposition.json from the event). Learned skills that cover a sub-goal are preferred in its
        call: the retrieved ones first."""
        from rvlab.agents.decompose import decompose

        learned = [s for s in shown + library if s.provenance.source == "learned"]
        decomposition = decompose(proposal.checks, self.world.observation(), learned)
        self._decomposition = decomposition
        if decomposition.subgoals or decomposition.notes:
            self.emit(ev.DecompositionReady(self._task_id, 0, decomposition.to_dict()))
        return decomposition
