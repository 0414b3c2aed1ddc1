"""`LearningLoop`: the Voyager cycle itself, task after task. It sets up the agents, the shared context
(`plumbing.LoopContext`) and the stages it composes (`proposing.Proposer`, `attempts.Attempts`,
`judging.Judge`, `storing.Storer`: each handed what it needs), runs the session (tasks, the summary after each,
the end of the run on a cancel or an error) and one task (propose and review, or re-enter a resumed one; its
attempts; the curriculum's memory).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Callable

from rvlab import events as ev
from rvlab.agents.critic import Critic
from rvlab.agents.curriculum import Curriculum, TaskProposal
from rvlab.agents.llm.timing import LLMTime
from rvlab.agents.planner import Planner
from rvlab.agents.reflection import Reflector
from rvlab.approval import ApprovalPolicy
from rvlab.config import Settings
from rvlab.loop.attempts import Attempts
from rvlab.loop.judging import Judge
from rvlab.loop.plumbing import Cancelled, Emit, LoopContext
from rvlab.loop.proposing import Proposer, SceneHome
from rvlab.loop.recording import RunRecord
from rvlab.loop.run_state import CurriculumMemory, ResumePoint, TaskStats
from rvlab.loop.storing import Storer

if TYPE_CHECKING:
    from rvlab.agents.llm.base import LLMBackend
    from rvlab.loop.ports import Library, Recorder, Runner, World


class LearningLoop:
    def __init__(self, settings: Settings, *, llm: LLMBackend, world: World, runner: Runner, library: Library,
                 policy: ApprovalPolicy, emit: Emit, recorder: Recorder | None = None,
                 frame_interval_s: float | None = None) -> None:
        self.settings, self.llm, self.library, self.policy, self.recorder = settings, llm, library, policy, recorder
        self.record = RunRecord(recorder)  # the one seam to the run directory (rvlab.loop.recording)
        self.ctx = LoopContext(settings, llm=llm, world=world, runner=runner, library=library, policy=policy,
                               emit=emit, record=self.record, frame_interval_s=frame_interval_s)
        self.curriculum = Curriculum(llm, settings)
        self.planner = Planner(llm, settings)
        self.critic = Critic(llm, settings)
        self.reflector = Reflector(llm, settings)
        self.run_id = self.record.run_id
        self.storer = Storer(self.ctx, self.run_id)
        self.proposer = Proposer(self.ctx, self.curriculum)
        self.attempts = Attempts(self.ctx, self.planner, Judge(self.ctx, self.critic, self.reflector, self.storer))
        self.memory = CurriculumMemory()
        self.tasks: list[TaskStats] = []
        self.next_task_id = 0
        self.resume_point: ResumePoint | None = None  # set by rvlab.runs.resume; taken by the next task
        # Tasks from people (a task file, a suite, `rvlab solve`): task i runs given[i]; None: the curriculum
        # proposes. `switch_world(scene, seed)` rebuilds the world for a task in another scene (build_session).
        self.given: list[Any] | None = None
        self.home_scene: tuple[str, int | None] = (settings.sim.scene, settings.sim.seed)  # a given task's default
        self.switch_world: Callable[[str, int | None], None] | None = None
        self.wall_offset_s = 0.0  # wall time of earlier segments of a resumed session
        self.stop_reason = ""  # set when an error ended the run early (in the summary as `stopped`)
        self.finished_early = ""  # a clean early end: the curriculum had no valid new task (`finished_early`)
        self.final_summary: dict[str, Any] | None = None  # the last run()'s summary, also when it raised

    def resume_from(self, tasks: list[TaskStats], memory: CurriculumMemory, next_task_id: int,
                    point: ResumePoint | None, wall_offset_s: float, llm_time: LLMTime) -> None:
        """Continue an interrupted session (`rvlab.runs.resume` folds its run directory into these): the tasks
        already finished, what the curriculum remembers, the next task id, where the interrupted task stood
        (taken by the next task), the wall time and LLM figures of the earlier segments."""
        self.tasks, self.memory, self.next_task_id = list(tasks), memory, next_task_id
        self.resume_point, self.wall_offset_s, self.ctx.llm_time = point, wall_offset_s, llm_time

    # --- what the session and the views read and set: the context's ------------------------------------------

    @property
    def world(self) -> World:
        return self.ctx.world

    @world.setter
    def world(self, world: World) -> None:  # a given task in another scene (build_session's switch_world)
        self.ctx.world = world

    @property
    def runner(self) -> Runner:
        return self.ctx.runner

    @runner.setter
    def runner(self, runner: Runner) -> None:
        self.ctx.runner = runner

    @property
    def state(self) -> str:
        return self.ctx.state

    @property
    def llm_time(self) -> LLMTime:
        return self.ctx.llm_time

    @property
    def frame_interval_s(self) -> float | None:
        return self.ctx.frame_interval_s

    @property
    def cancelled(self) -> bool:
        return self.ctx.cancel_event.is_set()

    def cancel(self) -> None:
        """Stop the run from any thread: the running attempt is killed and the world restored."""
        self.ctx.cancel()

    def stop_attempt(self) -> None:
        self.ctx.runner.stop()

    def emit(self, event: ev.Event) -> None:
        self.ctx.emit(event)

    def models(self) -> dict[str, str]:
        """The model per role (in the summary, `run_started` and a stored skill's provenance)."""
        return self.ctx.models()

    def _scenes(self) -> SceneHome:
        return SceneHome(self.home_scene, self.switch_world)

    # --- the run -----------------------------------------------------------------------------------------

    def run(self, n_tasks: int | None = None) -> dict[str, Any]:
        n = self.settings.loop.tasks if n_tasks is None else n_tasks
        if self.given is not None:
            n = min(n, max(0, len(self.given) - self.next_task_id))
            self.record.given_tasks(self.given)
        started = time.perf_counter()
        self.emit(ev.RunStarted(self.next_task_id, 0, self.run_id, self.llm.name, self.models(),
                                self.settings.sim.scene, self.settings.sim.seed, self.settings.to_dict()))
        try:
            for _ in range(n):
                self.ctx.check_cancel()
                task_id = self.next_task_id
                self.next_task_id += 1
                resume, self.resume_point = self.resume_point, None
                stats = self.run_task(task_id, resume if resume is not None and resume.task_id == task_id else None)
                if stats is not None:
                    self.tasks.append(stats)
                self.record.summary(lambda: self.summary(time.perf_counter() - started))
                if stats is not None and stats.ended == "no_proposal" and self.given is None:
                    # The curriculum has no valid new task: asking again would repeat what was refused.
                    self.finished_early = "the curriculum has no valid new task"
                    self.emit(ev.Notice(task_id, 0, "info", f"{self.finished_early}; the run ends here"))
                    break
            self.ctx.set_state("finished")
        except Cancelled:
            self.ctx.set_state("cancelled", "stopped by request; the world was restored")
        except Exception as exc:
            # An LLM error (or any other) ends the run, but the record still gets its summary and run_finished
            # with the reason (the recorder writes summary.json from run_finished); the task that was running
            # has no task_finished, so a resume re-enters it.
            from rvlab.agents.llm.base import LLMError

            self.stop_reason = f"{'LLM error' if isinstance(exc, LLMError) else type(exc).__name__}: {exc}"
            self.ctx.set_state("finished", f"stopped: {self.stop_reason}")
            self.final_summary = self.summary(time.perf_counter() - started)
            self.emit(ev.RunFinished(self.ctx.task_id, self.ctx.attempt, self.final_summary))
            raise
        summary = self.summary(time.perf_counter() - started)
        self.final_summary = summary
        self.emit(ev.RunFinished(self.ctx.task_id, self.ctx.attempt, summary))
        return summary

    def summary(self, wall_s: float) -> dict[str, Any]:
        done = [t for t in self.tasks if not t.skipped]
        successes = [t for t in done if t.success]
        tokens = sum(t.prompt_tokens + t.completion_tokens for t in self.tasks)
        models = self.models()
        distinct = sorted(set(models.values()))
        return {
            "run_id": self.run_id,
            "backend": self.llm.name,
            "backend_description": self.llm.describe(),
            "model": distinct[0] if len(distinct) == 1 else models,
            "scene": self.settings.sim.scene,
            "seed": self.settings.sim.seed,
            "tasks": [t.to_dict() for t in self.tasks],
            "success_rate": round(len(successes) / len(done), 4) if done else 0.0,
            # successes counted apart: by the checks, and on the LLM critic's word alone (critic-only tasks)
            "verified_by": {"checks": sum(not t.critic_only for t in successes),
                            "critic": sum(t.critic_only for t in successes)},
            "first_attempt_rate": round(sum(t.first_attempt_success for t in done) / len(done), 4) if done else 0.0,
            "mean_attempts": round(sum(t.attempts for t in done) / len(done), 3) if done else 0.0,
            "tokens_total": tokens,
            "llm_calls": sum(t.llm_calls for t in self.tasks),
            "llm_latency_s": round(sum(t.llm_latency_s for t in self.tasks), 3),
            # per role: seconds per verified task, prompt evaluation vs generation, cached share of the prompt
            "llm_time": self.llm_time.summary(len(successes)),
            "exec_wall_s": round(sum(t.exec_wall_s for t in self.tasks), 3),
            "disagreements": sum(t.disagreements for t in self.tasks),
            "cancelled": self.cancelled,
            "task_file": self.settings.loop.task_file or None,
            "wall_s": round(wall_s + self.wall_offset_s, 3),
            "stopped": self.stop_reason or None,  # why the run ended early (an LLM error), None when it did not
            "finished_early": self.finished_early or None,  # a clean early end (no new task), None when it did not
            "unstored": [t.unstored for t in self.tasks if t.unstored],  # verified skills the library refused
        }

    # --- one task ----------------------------------------------------------------------------------------

    def run_task(self, task_id: int, resume: ResumePoint | None = None) -> TaskStats | None:
        self.ctx.task_id, self.ctx.attempt = task_id, 0
        stats = resume.stats if resume is not None else TaskStats(task_id, "")
        if self.given is not None and resume is not None and resume.proposal is not None:
            spec = self.given[task_id]
            self.proposer.enter_scene(spec.scene, spec.seed, self._scenes())
        if self.settings.loop.scene_reset in ("per_task", "per_attempt"):
            self.world.reset()
        if resume is not None and resume.proposal is not None:
            self._resumed_task(TaskProposal.from_dict(resume.proposal), stats, resume)
            return stats
        proposal: TaskProposal | None = None
        for _ in range(4):  # regenerate requests
            proposal = self._propose(stats)
            self.ctx.check_cancel()
            if proposal is None and stats.ended == "invalid_task":
                self.emit(ev.TaskFinished(stats.task_id, 0, stats.to_dict()))
                return stats
            if proposal is None:
                stats.name, stats.skipped, stats.ended = "(no valid proposal)", True, "no_proposal"
                return stats
            self.emit(ev.ProposalReady(task_id, 0, proposal.to_dict()))
            self.ctx.set_state("awaiting_proposal", "approve, edit, regenerate or skip the proposed task")
            decision = self.policy.review_proposal(task_id, proposal.to_dict())
            if decision.action == "stop":
                self.ctx.stop_requested()
            if decision.action == "skip":
                stats.name, stats.skipped, stats.ended = proposal.name, True, "skipped"
                return stats
            if decision.action == "regenerate":
                continue
            if decision.proposal is not None:
                proposal = TaskProposal.from_dict(decision.proposal)
            break
        assert proposal is not None
        self.record.approved_task(task_id, proposal)  # the approved (maybe edited) task
        stats.name, stats.difficulty = proposal.name, proposal.difficulty
        stats.scene, stats.seed = self.settings.sim.scene, self.settings.sim.seed
        stats.critic_only = not proposal.checks
        self._attempts_from_start(proposal, stats)
        self._finish_task(proposal, stats)
        return stats

    def _propose(self, stats: TaskStats) -> TaskProposal | None:
        spec = self.given[self.ctx.task_id] if self.given is not None else None
        return self.proposer.propose(stats, self.memory, spec, self._scenes())

    def _resumed_task(self, proposal: TaskProposal, stats: TaskStats, resume: ResumePoint) -> None:
        stats.name, stats.difficulty = proposal.name, proposal.difficulty
        where = "its outcome was recorded" if resume.decided else f"re-running from attempt {resume.next_attempt}"
        self.emit(ev.Notice(stats.task_id, 0, "info", f"resuming task {proposal.name!r}: {where}"))
        if not resume.decided:
            self._attempts_from_start(proposal, stats, resume.next_attempt, list(resume.feedback),
                                      reused_first=resume.reused_first)
        self._finish_task(proposal, stats)

    def _attempts_from_start(self, proposal: TaskProposal, stats: TaskStats, *args: Any, **kwargs: Any) -> None:
        """The task's attempts, from its declared start when it has one (`rvlab.sim.start_state`: the arm brings
        it about, every attempt is reset to it, and the next task starts from the scene file again)."""
        if not proposal.start:
            self.attempts.run(proposal, stats, *args, **kwargs)
            return
        from rvlab.sim.start_state import StartFailed, bring_about

        try:
            reached = bring_about(self.world, proposal.start)  # type: ignore[arg-type]  # the session's sim World
        except StartFailed as exc:
            stats.ended, stats.failure = "invalid_task", f"its start could not be set up: {exc}"
            self.emit(ev.Notice(stats.task_id, 0, "error", f"task {proposal.name!r}: {stats.failure}"))
            return
        opened = ", ".join(f"{name} {fraction:.0%} open" for name, fraction in reached.items())
        self.emit(ev.Notice(stats.task_id, 0, "info", f"task {proposal.name!r} starts from its declared setup, "
                            f"brought about by the arm: {opened}"))
        self.ctx.frame()
        try:
            self.attempts.run(proposal, stats, *args, **kwargs)
        finally:
            self.world.clear_start()

    def _finish_task(self, proposal: TaskProposal, stats: TaskStats) -> None:
        if stats.success:
            self.memory.completed.append(proposal.name)
            self.memory.completed_tasks.append({"name": proposal.name, "description": proposal.description,
                                                "difficulty": proposal.difficulty})
        else:
            self.memory.failed.append({"name": proposal.name, "description": proposal.description,
                                       "reason": stats.ended})
        self.emit(ev.TaskFinished(stats.task_id, stats.attempts, stats.to_dict()))
