"""From an approved task to code that may run, attempt after attempt: retrieval (library search plus the
task's required skills), sub-goals, direct reuse of covering library skills (`direct_reuse`), the planner, and
the review of its code (a person's edit is validated and asked about again until it may run or is abandoned).
Each approved code goes on to the judge (`judging.Judge`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Iterable

from rvlab import events as ev
from rvlab.agents.curriculum import TaskProposal
from rvlab.agents.reflection import format_feedback
from rvlab.library.required import RequiredSkills, resolve_required
from rvlab.loop.direct_reuse import ReusePlan, build_reuse, is_verified
from rvlab.loop.judging import Judge
from rvlab.loop.run_state import TaskStats

if TYPE_CHECKING:
    from rvlab.agents.planner import PlannedSkill, Planner
    from rvlab.agents.subgoals import Decomposition
    from rvlab.loop.plumbing import LoopContext


def searches_first(reuse: str, given: bool, library: Iterable[Any]) -> bool:
    """Whether a run's first task searches the library before its first attempt, so that the embedding model is
    worth loading in the background from the start (`SkillLibrary.hold(warm=...)`): with the curriculum (its
    novelty is judged by meaning, its tasks name required skills), with `loop.reuse = plan`, and when no skill
    in `library` is one direct reuse may call (a seed library). Otherwise a given task may be done by direct
    reuse, which needs no vectors: loading torch and the model then would only take CPU from its attempt."""
    return not given or reuse != "direct" or not any(is_verified(r) for r in library)


def same_in_any_order(checks: Any, observation: dict[str, Any], learned: list[Any], decomposition: Decomposition
                      ) -> bool:
    """Whether `decomposition` (of `checks` with `learned` in this order) is what any order of `learned` gives,
    repeats included (the search's hits first, then the library): a sub-goal's call, and the one call of them all,
    is the first learned skill that covers it, so the reversed order gives the same sub-goals only when each is
    covered by one skill at most, and then every order does."""
    from rvlab.agents.decompose import decompose

    return decompose(checks, observation, learned[::-1]).to_dict() == decomposition.to_dict()


@dataclass
class TaskInputs:
    """What every attempt of one task is written and validated against: the task, the skills shown to the
    planner, every callable name and every library skill's keywords, and the task's sub-goals."""

    proposal: TaskProposal
    skills: list[Any]
    known: list[str]
    callable_skills: list[Any]
    decomposition: Decomposition

    def validate(self, planner: Planner, code: str, obs: dict[str, Any]) -> PlannedSkill:
        """The checks every code gets before it runs (planned, direct reuse's, or a person's edit)."""
        return planner.validate(code, self.proposal, obs, self.skills, self.known,
                                callable_skills=self.callable_skills, decomposition=self.decomposition)


class Attempts:
    """The attempts stage: handed the loop's context, the planner, and the judge each approved code goes to.
    `run` makes a task's attempts until one finishes it or the attempts run out; the task's figures and how it
    ended go into its `TaskStats`."""

    def __init__(self, ctx: LoopContext, planner: Planner, judge: Judge) -> None:
        self.ctx, self.planner, self.judge = ctx, planner, judge

    def _retrieve(self, proposal: TaskProposal) -> tuple[list[Any], RequiredSkills]:
        """The skills shown to the planner (search hits, then the required skills' stand-ins) and how the
        required skills resolved."""
        self.ctx.set_state("retrieving", f"searching the library for skills (top {self.ctx.settings.loop.top_k})")
        found: list[Any] = []
        seen: set[str] = set()
        try:
            hits = self.ctx.library.search(proposal.description, k=self.ctx.settings.loop.top_k)
        except Exception as exc:
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "warning", f"library search failed: {exc}"))
            hits = []
        required = resolve_required(self.ctx.library, proposal.required_skills)
        if required.describe():
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "warning" if required.unresolved else "info",
                                    f"required skills: {required.describe()}"))
        names = [h.name for h in hits] + [n for n in required.skills() if n not in {h.name for h in hits}]
        for name in names:
            if name in seen:
                continue
            try:
                found.append(self.ctx.library.get(name))
                seen.add(name)
            except Exception:
                continue
        return found, required

    def run(self, proposal: TaskProposal, stats: TaskStats, first_attempt: int = 1,
            feedback: list[str] | None = None, *, reused_first: bool = False) -> None:
        """The task's attempts from `first_attempt` (a resumed task re-enters with the feedback it had, and
        `reused_first` when its attempt 1 was direct reuse)."""
        feedback = [] if feedback is None else feedback
        fresh = first_attempt == 1 and not feedback
        # Direct reuse (rvlab.loop.direct_reuse): tried first, with no planner call, and on top of the planner's
        # retries, so a task it does not solve still gets every planned attempt (no task lost to direct reuse).
        # When no search can change it, it runs before the library is searched (`_unsearched`): the search (and
        # the embedding model it waits for) is then done only if a planned attempt follows.
        early = self._unsearched(proposal) if fresh else None
        if early is not None:
            reuse, task = early
        else:
            task = self._searched(proposal, stats)
            reuse = self._reuse_plan(task.decomposition, task.callable_skills) if fresh else None
        loop = self.ctx.settings.loop
        retries = loop.retries if proposal.checks else min(loop.retries, loop.critic_only_retries)
        last = retries + (1 if reuse is not None or reused_first else 0)
        attempt = first_attempt - 1
        while attempt < last:
            attempt += 1
            self.ctx.attempt = attempt
            stats.attempts = attempt
            self.ctx.check_cancel()
            if self.ctx.settings.loop.scene_reset == "per_attempt":
                self.ctx.world.reset()
            self.ctx.frame()
            obs = self.ctx.world.observation()
            if reuse is not None:
                direct, reuse = reuse, None
                outcome, lesson = self._direct_attempt(direct, task, obs, stats, attempt, last)
                if outcome == "done":
                    return
                if outcome == "plan":  # not tried (refused, or a person asked for a planned attempt)
                    attempt, last = attempt - 1, last - 1
                if lesson is not None:
                    feedback.append(lesson)
                if early is not None:  # the planned attempts to come show the planner the search's skills
                    task, early = self._searched(proposal, stats, task), None
                continue
            self.ctx.set_state("generating", f"attempt {attempt} of {last}: writing the skill")
            plan = self.planner.plan(proposal, obs, task.skills, feedback, known_skills=task.known,
                                     callable_skills=task.callable_skills, decomposition=task.decomposition,
                                     on_token=self.ctx.token("planner"))
            self.ctx.called(stats, plan.call)
            planned = plan.skill
            for mend in plan.mends:
                self.ctx.emit(ev.Notice(self.ctx.task_id, attempt, "info", f"mended: {mend}"))
            self.ctx.emit(ev.CodeReady(self.ctx.task_id, attempt, planned.code, list(planned.problems)))
            self.ctx.record.planned_code(self.ctx.task_id, attempt, planned.code)
            action, code, planned = self._review_code(attempt, planned,
                                                      lambda text: task.validate(self.planner, text, obs))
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
            judged = self.judge.execute_and_judge(proposal, planned, code, stats, attempt, last, task.decomposition)
            if judged.finished:
                return
            if judged.feedback is not None:
                feedback.append(judged.feedback)

    def _searched(self, proposal: TaskProposal, stats: TaskStats, unsearched: TaskInputs | None = None
                  ) -> TaskInputs:
        """What the planned attempts are written against: the search's skills (waiting for the embedding model
        if it is still loading), then those a sub-goal calls. After a direct attempt (`unsearched`), its listing
        and sub-goals stand: `_unsearched` proved that no search result changes them."""
        skills, required = self._retrieve(proposal)
        if unsearched is None:
            callable_skills = self.ctx.library.list()  # every skill's keywords, for validation (shown or not)
            task = TaskInputs(proposal, skills, self.ctx.library.names(), callable_skills,
                              self._decompose(proposal, skills, callable_skills))
        else:
            task = TaskInputs(proposal, skills, unsearched.known, unsearched.callable_skills,
                              unsearched.decomposition)
        stats.required_unresolved = list(required.unresolved)
        shown = {s.name for s in skills}
        for name in task.decomposition.shown_skills():  # a learned skill a sub-goal calls is shown, retrieved or not
            if name not in shown:
                skills.extend(s for s in task.callable_skills if s.name == name)
        return task

    def _unsearched(self, proposal: TaskProposal) -> tuple[ReusePlan, TaskInputs] | None:
        """The direct-reuse attempt and its inputs without searching the library, when no search could change
        them; None when the task goes through the search first (as every planned attempt does).

        Why it is safe: the search only orders the skills the decomposition looks at (the retrieved ones
        first), and a sub-goal's call is the first learned skill that covers it. Decomposed with the library's
        learned skills in their order and in the reverse order, the same sub-goals mean each is covered by one
        skill at most, so any order the search gives yields these sub-goals and this direct-reuse code. Not
        tried with `loop.reuse = plan`, with a required skill the library has no skill of that name for (it is
        resolved by meaning: a search), or with a shared library (a search may fetch skills its cache lacks)."""
        library = self.ctx.library
        if self.ctx.settings.loop.reuse != "direct" or getattr(library, "qdrant_url", ""):
            return None
        names = library.names()
        if any(str(n) not in names for n in proposal.required_skills if str(n).strip()):  # as resolve_required
            return None
        callable_skills = library.list()
        learned = [s for s in callable_skills if s.provenance.source == "learned"]
        if not learned:
            return None
        decomposition = self._decomposition(proposal, learned)
        reuse = build_reuse(decomposition, callable_skills)
        if reuse is None or not same_in_any_order(proposal.checks, self.ctx.world.observation(), learned,
                                                  decomposition):
            return None
        self._announce(decomposition)
        shown = [s for name in decomposition.shown_skills() for s in callable_skills if s.name == name]
        return reuse, TaskInputs(proposal, shown, names, callable_skills, decomposition)

    def _reuse_plan(self, decomposition: Decomposition, library: list[Any]) -> ReusePlan | None:
        """The direct-reuse attempt for this task when `loop.reuse = direct` and verified library skills cover
        every sub-goal; None otherwise."""
        if self.ctx.settings.loop.reuse != "direct":
            return None
        return build_reuse(decomposition, library)

    def _direct_attempt(self, reuse: ReusePlan, task: TaskInputs, obs: dict[str, Any], stats: TaskStats,
                        attempt: int, last: int) -> tuple[str, str | None]:
        """One attempt whose code rvlab wrote from the covering calls: validated like any code, shown (a person
        may approve, edit, skip, or regenerate: ask for a planned attempt instead), run and judged. Returns
        ("done", None) when the task is finished, ("failed", its feedback) or ("plan", None) when it did not run."""
        self.ctx.set_state("generating", f"attempt {attempt} of {last}: reusing {reuse.reused} directly "
                           "(no planner call)")

        def validate(text: str) -> PlannedSkill:
            return task.validate(self.planner, text, obs)

        planned = validate(reuse.code)
        if planned.problems:  # the same validation as a planned attempt: refused, the planner writes the code
            self.ctx.emit(ev.Notice(self.ctx.task_id, attempt, "warning", f"direct reuse of {reuse.reused} not "
                                    f"tried: {planned.problems[0]}"))
            return "plan", None
        stats.reused = reuse.reused
        built = planned.code  # the direct-reuse code as validated (its metadata completed): what a person may edit
        self.ctx.emit(ev.CodeReady(self.ctx.task_id, attempt, planned.code, [], reused=reuse.reused))
        self.ctx.record.planned_code(self.ctx.task_id, attempt, planned.code)
        action, code, planned = self._review_code(attempt, planned, validate, f"reused, not planned: {reuse.reused}; "
                                                  "approve, edit, or regenerate for a planned attempt instead")
        if action == "skip":
            stats.ended = "skipped"
            return "done", None
        if action == "regenerate":
            stats.reused = ""
            self.ctx.emit(ev.Notice(self.ctx.task_id, attempt, "info", "a planned attempt instead of direct reuse"))
            return "plan", None
        if planned.problems:  # a person's edit refused again and approved as it is
            stats.ended, stats.failure = "invalid_code", f"code refused before running: {planned.problems[0]}"
            return "failed", format_feedback(attempt, problems=planned.problems)
        judged = self.judge.execute_and_judge(task.proposal, planned, code, stats, attempt, last, task.decomposition,
                                              reuse=reuse, edited=code != built)
        return ("done", None) if judged.finished else ("failed", judged.feedback)

    def _review_code(self, attempt: int, generated: PlannedSkill, validate: Callable[[str], PlannedSkill],
                     ask: str = "approve, edit or regenerate the code") -> tuple[str, str, PlannedSkill]:
        """Ask the policy about the code: (action, code to run, its validation). A person's edit is never
        thrown away for the planner's next attempt: an edit that does not validate goes back to them with its
        problems (each names its line) until they fix it, abandon it (regenerate, skip, stop) or approve the
        same text again (then it is refused like generated code with problems, so any policy terminates)."""
        self.ctx.set_state("awaiting_code", ask)
        code, planned = generated.code, generated
        decision = self.ctx.policy.review_code(self.ctx.task_id, attempt, code, list(planned.problems))
        while True:
            if decision.action == "stop":
                self.ctx.stop_requested()
            if decision.action in ("skip", "regenerate"):
                return decision.action, code, planned
            if decision.code is None or decision.code == generated.code:
                return "approve", generated.code, generated
            if decision.code == code and planned is not generated:  # the same refused edit, approved again
                return "approve", code, planned
            code, planned = decision.code, validate(decision.code)
            self.ctx.emit(ev.CodeReady(self.ctx.task_id, attempt, code, list(planned.problems)))
            if not planned.problems:
                break
            # the problems travel with the CodeReady above: said once, not again in the notice
            self.ctx.emit(ev.Notice(self.ctx.task_id, attempt, "warning", "your edited code was not run (its problems "
                                    "are shown with it); fix it, or regenerate or skip"))
            self.ctx.set_state("awaiting_code", "fix the edited code, or regenerate or skip")
            decision = self.ctx.policy.review_code(self.ctx.task_id, attempt, code, list(planned.problems))
        # The record keeps both: code.py is what ran, generated.py what the planner wrote.
        self.ctx.emit(ev.Notice(self.ctx.task_id, attempt, "info", "the code was edited before running"))
        self.ctx.record.edited_code(self.ctx.task_id, attempt, generated.code, code)
        return "approve", code, planned

    def _decompose(self, proposal: TaskProposal, shown: list[Any], library: list[Any]) -> Decomposition:
        """The task's sub-goals (rvlab.agents.decompose) for the planner; shown and recorded (the recorder
        writes decomposition.json from the event). Learned skills that cover a sub-goal are preferred in its
        call: the retrieved ones first."""
        learned = [s for s in shown + library if s.provenance.source == "learned"]
        decomposition = self._decomposition(proposal, learned)
        self._announce(decomposition)
        return decomposition

    def _decomposition(self, proposal: TaskProposal, learned: list[Any]) -> Decomposition:
        """The sub-goals with `learned` as the skills a sub-goal's call may use, the first that covers it."""
        from rvlab.agents.decompose import decompose

        return decompose(proposal.checks, self.ctx.world.observation(), learned)

    def _announce(self, decomposition: Decomposition) -> None:
        if decomposition.subgoals or decomposition.notes or decomposition.pushes:
            self.ctx.emit(ev.DecompositionReady(self.ctx.task_id, 0, decomposition.to_dict()))
