"""One attempt's code, run and judged: the sandbox, the programmatic checks, the LLM critic, the verdict
policy, the record (`verdict_ready`), the policy's review, and then storing (`storing.Storer`) or the feedback
for the next attempt (reflection). `Judge.execute_and_judge` reads as that data flow (docs/ARCHITECTURE.md),
one step a method, and returns what became of the attempt (`AttemptOutcome`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rvlab import events as ev
from rvlab.agents.critic import decide, should_ask_critic
from rvlab.agents.curriculum import TaskProposal
from rvlab.agents.reflection import format_feedback
from rvlab.goals import vocabulary
from rvlab.loop.direct_reuse import ReusePlan
from rvlab.loop.run_state import TaskStats
from rvlab.loop.storing import Storer

if TYPE_CHECKING:
    from rvlab.agents.critic import Critic, CriticVerdict
    from rvlab.agents.planner import PlannedSkill
    from rvlab.agents.reflection import Reflector
    from rvlab.agents.subgoals import Decomposition
    from rvlab.loop.plumbing import LoopContext


def attempt_run_name(planned: PlannedSkill) -> str:
    """The name an attempt runs under in the sandbox (the root of its call chain). An attempt is no library
    skill yet, and its SKILL_METADATA name is the library's business until it is stored (agents.naming then
    renames a name the skill calls). So when the model names its skill after a library skill it calls, the
    attempt runs under another name: calling that library skill is composition, not a cycle. Seen with the
    1.5B model: a skill named like the library's stack skill, calling it, failed with "composition cycle"."""
    name = planned.name or "attempt"
    while name in planned.calls:
        name += "_attempt"
    return name


@dataclass
class Judgement:
    """What the judges made of one attempt: the checks' results, the critic's verdict (None: not asked), the
    verdict as recorded (`verdict.json`), whether it counts as a success, and why."""

    check_results: list[Any]
    critic: CriticVerdict | None
    verdict: dict[str, Any]
    success: bool
    reason: str


@dataclass(frozen=True)
class AttemptOutcome:
    """What became of one judged attempt: whether the task is finished (a success, or a person rejected the last
    attempt) and, when it goes on, the feedback for the next attempt."""

    finished: bool
    feedback: str | None = None


class Judge:
    """The judging stage: handed the loop's context, the critic and reflector it asks, and the storer a verified
    attempt goes to. The figures of the task go into its `TaskStats`."""

    def __init__(self, ctx: LoopContext, critic: Critic, reflector: Reflector, storer: Storer) -> None:
        self.ctx, self.critic, self.reflector, self.storer = ctx, critic, reflector, storer

    def execute_and_judge(self, proposal: TaskProposal, planned: PlannedSkill, code: str, stats: TaskStats,
                          attempt: int, last: int, decomposition: Decomposition | None,
                          reuse: ReusePlan | None = None, edited: bool = False) -> AttemptOutcome:
        """Run one attempt and judge it. `last`: the task's last attempt; `decomposition`: its sub-goals (their
        status goes into the verdict); `reuse`: the attempt is direct reuse (no planner call), `edited` when a
        person changed its code before it ran."""
        result = self._run_in_sandbox(planned, code, stats, attempt)
        stopped = result.get("ended") == "stopped"
        self.ctx.set_state("judging", "not judged: the attempt was stopped" if stopped else
                           "programmatic checks and the LLM critic")
        check_results = self._check(proposal, result, stopped)
        # whether `loop.critic` asks the critic: decided once, here, and passed to the verdict policy (after a
        # stop it is not called: the world was put back, so it would not see what the person saw)
        asked = should_ask_critic(self.ctx.settings.loop.critic, self.ctx.settings.loop.verdict_policy, check_results)
        critic = self._critic_call(proposal, code, result, stats) if asked and not stopped else None
        judged: Judgement | None = None
        while True:
            if judged is None:
                judged = self._apply_verdict_policy(result, check_results, critic, asked or critic is not None,
                                                    stopped, stats, decomposition, reuse)
                self.ctx.emit(ev.VerdictReady(self.ctx.task_id, attempt, judged.verdict))  # the recorder: verdict.json
            action, success = self._review_verdict(attempt, judged)
            if action != "ask_critic":
                break
            if critic is None and not stopped:  # a person wants the opinion `loop.critic` did not ask for
                critic, asked, judged = self._critic_call(proposal, code, result, stats), True, None
        self._record_uses(planned, success)
        if success:
            stats.success = True
            stats.first_attempt_success = attempt == 1
            stats.ended, stats.failure = "success", ""
            stats.reuse_verified = reuse is not None
            if reuse is not None and reuse.single and not edited:
                self.storer.solved_by_reuse(reuse.refs[0], stats)  # that skill again: nothing new to store
            else:  # direct reuse's composite is named for what it does (no model proposed a name)
                self.storer.store(proposal, planned, code, judged.verdict, stats,
                                  generic_name=reuse is not None and not edited, decomposition=decomposition)
            return AttemptOutcome(True)
        stats.ended, stats.failure = "failed", judged.reason
        if action == "reject" and attempt >= last:
            return AttemptOutcome(True)
        return AttemptOutcome(False, self._feedback(proposal, code, result, judged, stats, attempt, last,
                                                    reflect=reuse is None))

    def _run_in_sandbox(self, planned: PlannedSkill, code: str, stats: TaskStats, attempt: int) -> dict[str, Any]:
        """The code in the sandbox, frames and log lines streamed; its result as a dict (the recorder writes
        result.json, logs.txt, pre.json and post.json from `execution_finished`)."""
        self.ctx.set_state("executing", f"running {planned.name} in the sandbox")
        self.ctx.emit(ev.ExecutionStarted(self.ctx.task_id, attempt, planned.name))
        remove_listener = None
        if self.ctx.frame_interval_s:
            remove_listener = self.ctx.world.add_listener(
                lambda w: self.ctx.emit(ev.Frame(self.ctx.task_id, attempt, w.observation())),
                self.ctx.frame_interval_s)
        try:
            result = self.ctx.runner.run(code, {}, attempt_run_name(planned),
                                         on_log=lambda line: self.ctx.emit(ev.LogLine(self.ctx.task_id, attempt, line)))
        finally:
            if remove_listener is not None:
                remove_listener()
        result_dict = result.to_dict()
        stats.exec_wall_s += float(result_dict.get("wall_time_s") or 0.0)
        stats.exec_sim_s += float(result_dict.get("sim_time_s") or 0.0)
        self.ctx.emit(ev.ExecutionFinished(self.ctx.task_id, attempt, result_dict))
        self.ctx.frame()  # the sandbox restored the world on a failed ending: show what is there now
        self.ctx.check_cancel()
        return result_dict

    def _check(self, proposal: TaskProposal, result: dict[str, Any], stopped: bool) -> list[Any]:
        """The task's checks on the before/after observations. They run even when the skill raised or returned
        false: they report what actually happened. Not after a stop: the world was put back, so neither judge
        would see what the person saw."""
        pre, post = result.get("pre"), result.get("post")
        return vocabulary.evaluate_all(proposal.checks, pre, post) if pre and post and not stopped else []

    def _critic_call(self, proposal: TaskProposal, code: str, result: dict[str, Any], stats: TaskStats
                     ) -> CriticVerdict:
        """One LLM critic call on the attempt, counted in the task's calls and tokens."""
        critic = self.critic.judge(proposal, result.get("pre"), result.get("post"), code, result,
                                   on_token=self.ctx.token("critic"))
        self.ctx.called(stats, critic.call)
        return critic.verdict

    def _apply_verdict_policy(self, result: dict[str, Any], check_results: list[Any],
                              critic_verdict: CriticVerdict | None, asked: bool, stopped: bool, stats: TaskStats,
                              decomposition: Decomposition | None, reuse: ReusePlan | None = None) -> Judgement:
        """`loop.verdict_policy` over checks and critic, and what ran: the verdict as recorded and shown.
        `asked`: whether the critic was asked (the decision `execute_and_judge` made, not made again here)."""
        loop = self.ctx.settings.loop
        verdict = decide(check_results, critic_verdict, loop.verdict_policy, critic_asked=asked,
                         critic_mode=loop.critic)
        success = verdict.success and bool(result.get("ok"))
        if stopped:
            reason = "you stopped the attempt, so it was not judged; the world was restored"
        elif result.get("ok"):
            reason = verdict.reason
        elif result.get("ended") == "returned":
            reason = f"run() returned {result.get('returned')!r} (the skill reports failure); {verdict.reason}"
        else:
            reason = f"the skill did not finish (ended: {result.get('ended')}); {verdict.reason}"
        verdict_dict = {"success": success, "checks": [r.to_dict() for r in check_results],
                        "checks_passed": verdict.checks_passed,
                        "critic": critic_verdict.to_dict() if critic_verdict is not None else None,
                        "critic_success": verdict.critic_success, "agreement": verdict.agreement,
                        "policy": verdict.policy, "reason": reason, "execution_ok": bool(result.get("ok"))}
        if decomposition is not None and decomposition.subgoals and check_results:
            verdict_dict["subgoals"] = decomposition.status(check_results)
        if reuse is not None:
            verdict_dict["reused"] = reuse.reused  # direct reuse, not planned (the lab says so)
        stats.checks_passed, stats.critic_success = verdict.checks_passed, verdict.critic_success
        if verdict.agreement is False:
            stats.disagreements += 1
        return Judgement(check_results, critic_verdict, verdict_dict, success, reason)

    def _review_verdict(self, attempt: int, judged: Judgement) -> tuple[str, bool]:
        """The policy's decision on the verdict: (its action, whether the attempt counts as a success)."""
        self.ctx.set_state("awaiting_verdict", "accept, reject, override or retry")
        decision = self.ctx.policy.review_verdict(self.ctx.task_id, attempt, judged.verdict)
        success = judged.success
        if decision.action == "ask_critic":
            return decision.action, success  # judged again with the critic's opinion, then asked again
        if decision.action == "stop":
            self.ctx.stop_requested()
        if decision.action == "override":
            success = bool(decision.success)
        elif decision.action == "reject":
            success = False
        elif decision.action == "retry":
            success = False
        if decision.action != "accept":
            self.ctx.record.verdict_decision(self.ctx.task_id, attempt, {"action": decision.action, "success": success,
                                                                         "note": decision.note})
            self.ctx.emit(ev.Notice(self.ctx.task_id, attempt, "info",
                                    f"verdict {decision.action}: the attempt counts as "
                                    f"{'success' if success else 'failure'}"))
        return decision.action, success

    def _record_uses(self, planned: PlannedSkill, success: bool) -> None:
        """One use (and a success) of every library skill the code calls."""
        for callee in planned.calls:
            try:
                self.ctx.library.record_use(callee, success)
            except Exception:
                pass

    def _feedback(self, proposal: TaskProposal, code: str, result: dict[str, Any], judged: Judgement,
                  stats: TaskStats, attempt: int, last: int, reflect: bool = True) -> str:
        """What a failed attempt teaches the next one: its error, failed checks, and a reflection (not on the
        last attempt, nor when every check passed and `loop.reflection = when_checks_fail`, nor for direct
        reuse (`reflect` False): code no model wrote is fed back as its facts, with no model call)."""
        self.ctx.set_state("reflecting", "analysing the failure for the next attempt")
        reflection = None
        check_results = judged.check_results
        checks_all_passed = bool(check_results) and all(r.passed for r in check_results)
        skip_reflection = self.ctx.settings.loop.reflection == "when_checks_fail" and checks_all_passed
        if reflect and attempt < last and not skip_reflection:
            refl = self.reflector.reflect(proposal, code, result, check_results, on_token=self.ctx.token("reflection"))
            if refl.call is not None:
                self.ctx.called(stats, refl.call)
            reflection = refl.reflection
            self.ctx.emit(ev.ReflectionReady(self.ctx.task_id, attempt, reflection.to_dict()))
        # The judge that decided is the one fed back: with checks, their numbers (the 1.5B critic contradicted
        # them in most attempts, e.g. "not at the target" for a cube 1 mm away); without checks, the critic.
        return format_feedback(attempt, result=result, check_results=check_results, reflection=reflection,
                               critic=None if check_results else judged.critic)
