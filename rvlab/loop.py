"""The learning loop: propose -> (approve) -> retrieve -> write code -> (approve) -> run sandboxed -> verify
-> (approve) -> store, or reflect and retry.

One object drives every run, headless or in the lab. Its only output is typed events (`rvlab.events`); its
only input is an approval policy (`rvlab.approval`). It holds no UI code. Cancelling at any point leaves
the world restored (the sandbox restores it on every non-returned ending) and the library consistent
(skills are stored with one atomic write, after the verdict).
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

from rvlab import events as ev
from rvlab.agents import checks as checks_mod
from rvlab.agents.critic import Critic, decide
from rvlab.agents.llm.timing import LLMTime
from rvlab.agents.curriculum import Curriculum, TaskProposal, ladder_done
from rvlab.agents.planner import Planner
from rvlab.agents.prompts import LLMCall, SkillInfo
from rvlab.agents.reflection import Reflector, format_feedback
from rvlab.approval import ApprovalPolicy
from rvlab.config import Settings
from rvlab.agents import naming

STATES = ("idle", "proposing", "awaiting_proposal", "retrieving", "generating", "awaiting_code", "executing",
          "judging", "awaiting_verdict", "reflecting", "awaiting_store", "storing", "finished", "cancelled")

Emit = Callable[[ev.Event], None]


class Cancelled(BaseException):
    """The run was cancelled (by a person, or `stop` from a policy).

    A BaseException so that it passes through backends' and agents' `except Exception` handlers: raised
    from the token callback, it ends a streaming LLM call at once."""


@dataclass
class TaskStats:
    """Per-task figures, the rows of the headless table and of reports."""

    task_id: int
    name: str
    difficulty: int = 0
    success: bool = False
    attempts: int = 0
    first_attempt_success: bool = False
    llm_calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    llm_latency_s: float = 0.0
    exec_wall_s: float = 0.0
    exec_sim_s: float = 0.0
    checks_passed: bool | None = None
    critic_success: bool | None = None
    disagreements: int = 0
    skill: str | None = None
    skipped: bool = False
    ended: str = ""
    checks_origin: str = ""  # given tasks: given | phrase_rules | llm | none
    critic_only: bool = False  # no programmatic checks: the LLM critic alone judged the task
    failure: str = ""  # why the task failed (the last attempt's failed check or error); "" on success
    scene: str = ""
    seed: int | None = None
    unstored: str = ""  # verified, but the library refused it: why, where its code is kept, the command to add it
    required_unresolved: list[str] = field(default_factory=list)  # required skills the library has no stand-in for
    same_as: str = ""  # verified but not stored: the library skill (ref) that does the same (rvlab.library.sameness)

    def add_call(self, call: LLMCall) -> None:
        self.llm_calls += 1
        self.prompt_tokens += call.response.prompt_tokens
        self.completion_tokens += call.response.completion_tokens
        self.llm_latency_s += call.response.latency_s

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["llm_latency_s"] = round(self.llm_latency_s, 3)
        data["exec_wall_s"] = round(self.exec_wall_s, 3)
        data["exec_sim_s"] = round(self.exec_sim_s, 3)
        return data


@dataclass
class CurriculumMemory:
    completed: list[str] = field(default_factory=list)
    failed: list[dict[str, Any]] = field(default_factory=list)
    completed_tasks: list[dict[str, Any]] = field(default_factory=list)  # name, description, difficulty

    def hardest(self) -> int:
        """The highest difficulty completed so far: the curriculum never proposes below it."""
        return max((int(t.get("difficulty") or 0) for t in self.completed_tasks), default=0)


@dataclass
class ResumePoint:
    """Where an interrupted task stood, read back from its run directory (`rvlab.runs.resume`).

    The loop re-enters the task instead of proposing a new one: `proposal` is the approved task (None: it
    was never approved, so propose again), `stats` already counts what was spent, `next_attempt` is the
    first attempt without a recorded outcome (it is re-run from the start), `feedback` is what the earlier
    attempts taught, and `decided` means the outcome is recorded and only the bookkeeping is left.
    """

    task_id: int
    stats: TaskStats
    proposal: dict[str, Any] | None = None
    next_attempt: int = 1
    feedback: list[str] = field(default_factory=list)
    decided: bool = False


class LearningLoop:
    def __init__(self, settings: Settings, *, llm: Any, world: Any, runner: Any, library: Any,
                 policy: ApprovalPolicy, emit: Emit, recorder: Any = None, frame_interval_s: float | None = None,
                 memory: CurriculumMemory | None = None, start_task_id: int = 0) -> None:
        self.settings = settings
        self.llm, self.world, self.runner, self.library = llm, world, runner, library
        self.policy, self._emit, self.recorder = policy, emit, recorder
        self.curriculum = Curriculum(llm, settings)
        self.planner = Planner(llm, settings)
        self.critic = Critic(llm, settings)
        self.reflector = Reflector(llm, settings)
        self.memory = memory or CurriculumMemory()
        self.tasks: list[TaskStats] = []
        self.state = "idle"
        self.next_task_id = start_task_id
        self._cancel = threading.Event()
        self._task_id = 0
        self._attempt = 0
        self.frame_interval_s = frame_interval_s
        self.run_id = getattr(recorder, "run_id", "") if recorder is not None else ""
        self.resume_point: ResumePoint | None = None  # set by rvlab.runs.resume; taken by the next task
        # Tasks from people (a task file, a suite, `rvlab solve`): task i runs given[i]; None: the curriculum
        # proposes. `switch_world(scene, seed)` rebuilds the world for a task in another scene (build_session).
        self.given: list[Any] | None = None
        self.home_scene: tuple[str, int | None] = (settings.sim.scene, settings.sim.seed)  # a given task's default
        self.switch_world: Callable[[str, int | None], None] | None = None
        self._decomposition: Any = None  # the current task's sub-goals (rvlab.agents.decompose)
        self._required: Any = None  # the current task's required skills, resolved (rvlab.library.required)
        self.wall_offset_s = 0.0  # wall time of earlier segments of a resumed session
        self.llm_time = LLMTime()  # what the server said about each call's time (a resume seeds it)
        self.stop_reason = ""  # set when an error ended the run early (in the summary as `stopped`)
        self.finished_early = ""  # a clean early end: the curriculum had no valid new task (`finished_early`)
        self.final_summary: dict[str, Any] | None = None  # the last run()'s summary, also when it raised

    # --- plumbing ----------------------------------------------------------------------------------------

    def emit(self, event: ev.Event) -> None:
        if self.recorder is not None:
            self.recorder(event)
        self._emit(event)

    def _state(self, state: str, detail: str = "") -> None:
        self.state = state
        self.emit(ev.StateChanged(self._task_id, self._attempt, state, detail))

    def _check_cancel(self) -> None:
        if self._cancel.is_set():
            raise Cancelled()

    def cancel(self) -> None:
        """Stop the run from any thread: the running attempt is killed and the world restored."""
        self._cancel.set()
        self.stop_attempt()

    def stop_attempt(self) -> None:
        stop = getattr(self.runner, "stop", None)
        if stop is not None:
            stop()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def _token(self, role: str) -> Callable[[str], None]:
        def on_token(text: str) -> None:
            if self._cancel.is_set():
                raise Cancelled()
            self.emit(ev.TokenStreamed(self._task_id, self._attempt, role, text))

        return on_token

    def _stop_requested(self) -> None:
        """A policy answered "stop": the same as cancel() from the loop's own thread."""
        self._cancel.set()
        raise Cancelled()

    def _frame(self) -> None:
        """One frame of the current world (after a reset or restore), so a view never shows a stale scene."""
        if self.frame_interval_s:
            self.emit(ev.Frame(self._task_id, self._attempt, self.world.observation()))

    def _called(self, stats: TaskStats, call: LLMCall) -> None:
        stats.add_call(call)
        r = call.response
        self.llm_time.add(call.role, r.latency_s, r.extra, r.prompt_tokens, r.completion_tokens)
        self.emit(ev.LLMCalled(self._task_id, self._attempt, call.role, r.model, r.backend, r.prompt_tokens,
                               r.completion_tokens, round(r.latency_s, 3)))
        if self.recorder is not None:
            self.recorder.llm.write({"task_id": self._task_id, "attempt": self._attempt, "role": call.role,
                                     "model": r.model, "backend": r.backend, "prompt": call.prompt,
                                     "prompt_tokens_estimate": call.prompt_tokens_estimate, "completion": r.text,
                                     "prompt_tokens": r.prompt_tokens, "completion_tokens": r.completion_tokens,
                                     "latency_s": r.latency_s, "extra": r.extra})

    def _library_summary(self) -> list[Any]:
        try:
            return list(self.library.list())
        except Exception:  # a damaged library must not stop learning; doctor repairs it
            return []

    # --- the run -----------------------------------------------------------------------------------------

    def run(self, n_tasks: int | None = None) -> dict[str, Any]:
        n = self.settings.loop.tasks if n_tasks is None else n_tasks
        if self.given is not None:
            n = min(n, max(0, len(self.given) - self.next_task_id))
            if self.recorder is not None:  # what a resume re-reads, whatever becomes of the task file
                self.recorder.write_file("tasks.json", {"tasks": [t.to_dict() for t in self.given]})
        started = time.perf_counter()
        self.emit(ev.RunStarted(self.next_task_id, 0, self.run_id, self.llm.name, self.models(),
                                self.settings.sim.scene, self.settings.sim.seed, self.settings.to_dict()))
        try:
            for _ in range(n):
                self._check_cancel()
                task_id = self.next_task_id
                self.next_task_id += 1
                resume, self.resume_point = self.resume_point, None
                stats = self.run_task(task_id, resume if resume is not None and resume.task_id == task_id else None)
                if stats is not None:
                    self.tasks.append(stats)
                if self.recorder is not None:
                    self.recorder.write_summary(self.summary(time.perf_counter() - started))
                if stats is not None and stats.ended == "no_proposal" and self.given is None:
                    # The curriculum has no valid new task: asking again would repeat what was refused.
                    self.finished_early = "the curriculum has no valid new task"
                    self.emit(ev.Notice(task_id, 0, "info", f"{self.finished_early}; the run ends here"))
                    break
            self._state("finished")
        except Cancelled:
            self._state("cancelled", "stopped by request; the world was restored")
        except Exception as exc:
            # An LLM error (or any other) ends the run, but the record still gets its summary and run_finished
            # with the reason; the task that was running has no task_finished, so a resume re-enters it.
            from rvlab.agents.llm.base import LLMError

            self.stop_reason = f"{'LLM error' if isinstance(exc, LLMError) else type(exc).__name__}: {exc}"
            self._state("finished", f"stopped: {self.stop_reason}")
            self.final_summary = self.summary(time.perf_counter() - started)
            self.emit(ev.RunFinished(self._task_id, self._attempt, self.final_summary))
            if self.recorder is not None:
                self.recorder.write_summary(self.final_summary)
            raise
        summary = self.summary(time.perf_counter() - started)
        self.final_summary = summary
        self.emit(ev.RunFinished(self._task_id, self._attempt, summary))
        if self.recorder is not None:
            self.recorder.write_summary(summary)
        return summary

    def models(self) -> dict[str, str]:
        if self.llm.name == "scripted":
            return {role: "scripted" for role in self.settings.llm.roles}
        return {role: self.settings.llm.model_for(role) for role in self.settings.llm.roles}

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

    def _propose(self, stats: TaskStats, request: str = "") -> TaskProposal | None:
        if self.given is not None:
            return self._given_task(stats)
        obs = self.world.observation()
        if self.settings.loop.curriculum == "ladder" and not request:
            # The built-in ladder instead of an LLM curriculum (a lever for small models: no tokens spent on
            # choosing tasks); labelled `source: ladder` in every proposal.
            from rvlab.agents.curriculum import ladder_proposal

            self._state("proposing", "taking the next task of the built-in ladder (loop.curriculum = ladder)")
            proposal = ladder_proposal(obs, self.memory.completed, self.memory.failed)
            if proposal is not None:
                return proposal
            self.emit(ev.Notice(self._task_id, 0, "info", "the ladder is done for this scene: the curriculum now "
                                "proposes tasks that build on the library"))
        self._state("proposing", "asking the curriculum for the next task")
        past_ladder = request == "" and ladder_done(obs, self.memory.completed, self.memory.failed)
        result = self.curriculum.propose(obs, self._library_summary(), self.memory.completed, self.memory.failed,
                                         request=request, on_token=self._token("curriculum"),
                                         similar=None if request else self._most_similar_completed,
                                         min_difficulty=0 if request else self.memory.hardest(),
                                         fallback=not past_ladder)
        for call in result.calls:
            self._called(stats, call)
        if result.proposal is None:
            self.emit(ev.Notice(self._task_id, 0, "warning", "the curriculum gave no valid new task: " +
                                "; ".join(result.problems[:3])))
        elif result.fallback:
            self.emit(ev.Notice(self._task_id, 0, "warning", f"every curriculum reply was invalid "
                                f"({'; '.join(result.problems[:2])}); using the ladder's next task "
                                f"{result.proposal.name!r} instead (loop.curriculum_fallback)"))
        return result.proposal

    def _given_task(self, stats: TaskStats) -> TaskProposal | None:
        """The next task from a person: its scene, then its checks (given, phrase rules or the LLM), shown
        before anything runs; a task whose checks do not fit the scene fails here with the problems named."""
        from rvlab.tasks.given import describe_checks, prepare

        assert self.given is not None
        spec = self.given[self._task_id]
        self._enter_scene(spec.scene, spec.seed)
        stats.name, stats.scene, stats.seed = spec.name, self.settings.sim.scene, self.settings.sim.seed
        self._state("proposing", f"preparing the given task {spec.name!r}")
        source = "suite" if self.settings.loop.task_file else "user"
        prepared = prepare(spec, self.world.observation(), llm=self.llm, settings=self.settings,
                           library=self._library_summary(), source=source, on_token=self._token("curriculum"))
        for call in prepared.calls:
            self._called(stats, call)
        stats.checks_origin = prepared.checks_origin
        if prepared.proposal is None:
            stats.ended, stats.failure = "invalid_task", "; ".join(prepared.problems[:3])
            self.emit(ev.Notice(self._task_id, 0, "error", f"task {spec.name!r} cannot run in scene "
                                f"{self.settings.sim.scene}: {stats.failure}"))
            return None
        stats.critic_only = prepared.critic_only
        origin = {"given": "as given", "phrase_rules": "from the phrase rules", "llm": "derived by the LLM",
                  "none": ""}[prepared.checks_origin]
        if prepared.critic_only:
            why = f" ({'; '.join(prepared.problems[:2])})" if prepared.problems else ""
            self.emit(ev.Notice(self._task_id, 0, "warning", f"task {spec.name!r} has no programmatic checks{why}: "
                                "critic-only, judged by the LLM critic alone"))
        else:
            self.emit(ev.Notice(self._task_id, 0, "info", f"checks {origin}: "
                                f"{describe_checks(prepared.proposal.checks)}"))
        return prepared.proposal

    def _enter_scene(self, scene: str | None, seed: int | None) -> None:
        """Put the world in the task's scene and layout (a given task may name either)."""
        scene = scene or self.home_scene[0]
        seed = seed if seed is not None else self.home_scene[1]
        if scene == self.settings.sim.scene and seed == self.settings.sim.seed:
            return
        if scene != self.settings.sim.scene:
            if self.switch_world is None:
                raise RuntimeError("this loop cannot change scenes (no switch_world)")
            self.switch_world(scene, seed)
        else:
            self.world.relayout(seed)
        self.settings.sim.scene, self.settings.sim.seed = scene, seed
        self.emit(ev.Notice(self._task_id, 0, "info", f"scene {scene}, seed {seed}"))
        self._frame()

    def run_task(self, task_id: int, resume: ResumePoint | None = None) -> TaskStats | None:
        self._task_id, self._attempt = task_id, 0
        stats = resume.stats if resume is not None else TaskStats(task_id, "")
        if self.given is not None and resume is not None and resume.proposal is not None:
            spec = self.given[task_id]
            self._enter_scene(spec.scene, spec.seed)
        if self.settings.loop.scene_reset in ("per_task", "per_attempt"):
            self.world.reset()
        if resume is not None and resume.proposal is not None:
            self._resumed_task(TaskProposal.from_dict(resume.proposal), stats, resume)
            return stats
        proposal: TaskProposal | None = None
        for _ in range(4):  # regenerate requests
            proposal = self._propose(stats)
            self._check_cancel()
            if proposal is None and stats.ended == "invalid_task":
                self.emit(ev.TaskFinished(stats.task_id, 0, stats.to_dict()))
                return stats
            if proposal is None:
                stats.name, stats.skipped, stats.ended = "(no valid proposal)", True, "no_proposal"
                return stats
            self.emit(ev.ProposalReady(task_id, 0, proposal.to_dict()))
            self._state("awaiting_proposal", "approve, edit, regenerate or skip the proposed task")
            decision = self.policy.review_proposal(task_id, proposal.to_dict())
            if decision.action == "stop":
                self._stop_requested()
            if decision.action == "skip":
                stats.name, stats.skipped, stats.ended = proposal.name, True, "skipped"
                return stats
            if decision.action == "regenerate":
                continue
            if decision.proposal is not None:
                proposal = TaskProposal.from_dict(decision.proposal)
            break
        assert proposal is not None
        if self.recorder is not None:  # the approved (maybe edited) task: what a resume re-enters
            self.recorder.write_attempt_file(task_id, 0, "task.json", proposal.to_dict())
        stats.name, stats.difficulty = proposal.name, proposal.difficulty
        stats.scene, stats.seed, stats.critic_only = self.settings.sim.scene, self.settings.sim.seed, not proposal.checks
        self._attempts(proposal, stats)
        self._finish_task(proposal, stats)
        return stats

    def _resumed_task(self, proposal: TaskProposal, stats: TaskStats, resume: ResumePoint) -> None:
        stats.name, stats.difficulty = proposal.name, proposal.difficulty
        where = "its outcome was recorded" if resume.decided else f"re-running from attempt {resume.next_attempt}"
        self.emit(ev.Notice(stats.task_id, 0, "info", f"resuming task {proposal.name!r}: {where}"))
        if not resume.decided:
            self._attempts(proposal, stats, resume.next_attempt, list(resume.feedback))
        self._finish_task(proposal, stats)

    def _most_similar_completed(self, description: str) -> tuple[str, float]:
        """The completed task whose description is closest in meaning (the library's embedder): novelty is
        judged by what a task asks, not by its name."""
        done = [t for t in self.memory.completed_tasks if t.get("description")]
        if not done:
            return "", 0.0
        try:
            embedder = self.library.embedder
            query = embedder.embed_one(description)
            vectors = embedder.embed([str(t["description"]) for t in done])
        except Exception as exc:  # novelty is then judged by name only; say so once per proposal
            self.emit(ev.Notice(self._task_id, 0, "warning", f"novelty by meaning unavailable: {exc}"))
            return "", 0.0
        scores = [sum(a * b for a, b in zip(query, v)) for v in vectors]  # unit vectors: cosine similarity
        best = max(range(len(done)), key=lambda i: scores[i])
        return str(done[best]["name"]), float(scores[best])

    def _finish_task(self, proposal: TaskProposal, stats: TaskStats) -> None:
        if stats.success:
            self.memory.completed.append(proposal.name)
            self.memory.completed_tasks.append({"name": proposal.name, "description": proposal.description,
                                                "difficulty": proposal.difficulty})
        else:
            self.memory.failed.append({"name": proposal.name, "description": proposal.description,
                                       "reason": stats.ended})
        self.emit(ev.TaskFinished(stats.task_id, stats.attempts, stats.to_dict()))

    def _retrieve(self, proposal: TaskProposal) -> list[Any]:
        self._state("retrieving", f"searching the library for skills (top {self.settings.loop.top_k})")
        found: list[Any] = []
        seen: set[str] = set()
        try:
            hits = self.library.search(proposal.description, k=self.settings.loop.top_k)
        except Exception as exc:
            self.emit(ev.Notice(self._task_id, 0, "warning", f"library search failed: {exc}"))
            hits = []
        from rvlab.library.required import resolve_required

        required = resolve_required(self.library, proposal.required_skills)
        if required.describe():
            self.emit(ev.Notice(self._task_id, 0, "warning" if required.unresolved else "info",
                                f"required skills: {required.describe()}"))
        self._required = required
        names = [h.name for h in hits] + [n for n in required.skills() if n not in {h.name for h in hits}]
        for name in names:
            if name in seen:
                continue
            try:
                found.append(self.library.get(name))
                seen.add(name)
            except Exception:
                continue
        return found

    def _attempts(self, proposal: TaskProposal, stats: TaskStats, first_attempt: int = 1,
                  feedback: list[str] | None = None) -> None:
        skills = self._retrieve(proposal)
        known = self.library.names()
        callable_skills = self.library.list()  # every skill's keywords, for validation (shown or not)
        decomposition = self._decompose(proposal, skills, callable_skills)
        stats.required_unresolved = list(self._required.unresolved) if self._required is not None else []
        shown = {getattr(s, "name", None) for s in skills}
        for name in decomposition.shown_skills():  # a learned skill a sub-goal calls is shown, retrieved or not
            if name not in shown:
                skills.extend(s for s in callable_skills if getattr(s, "name", None) == name)
        feedback = [] if feedback is None else feedback
        retries = self.settings.loop.retries
        attempt = first_attempt - 1
        while attempt < retries:
            attempt += 1
            self._attempt = attempt
            stats.attempts = attempt
            self._check_cancel()
            if self.settings.loop.scene_reset == "per_attempt":
                self.world.reset()
            self._frame()
            obs = self.world.observation()
            self._state("generating", f"attempt {attempt} of {retries}: writing the skill")
            plan = self.planner.plan(proposal, obs, skills, feedback, known_skills=known,
                                     callable_skills=callable_skills, decomposition=decomposition,
                                     on_token=self._token("planner"))
            self._called(stats, plan.call)
            planned = plan.skill
            self.emit(ev.CodeReady(self._task_id, attempt, planned.code, list(planned.problems)))
            if self.recorder is not None:
                self.recorder.write_attempt_file(self._task_id, attempt, "code.py", planned.code)
            action, code, planned = self._review_code(
                attempt, planned, lambda text: self.planner.validate(text, proposal, obs, skills, known,
                                                                     callable_skills=callable_skills))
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
            if self._execute_and_judge(proposal, planned, code, stats, feedback, attempt):
                return

    def _review_code(self, attempt: int, generated: Any, validate: Callable[[str], Any]) -> tuple[str, str, Any]:
        """Ask the policy about the code: (action, code to run, its validation). A person's edit is never
        thrown away for the planner's next attempt: an edit that does not validate goes back to them with its
        problems (each names its line) until they fix it, abandon it (regenerate, skip, stop) or approve the
        same text again (then it is refused like generated code with problems, so any policy terminates)."""
        self._state("awaiting_code", "approve, edit or regenerate the code")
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
            self.emit(ev.Notice(self._task_id, attempt, "warning", f"your edited code was not run: "
                                f"{planned.problems[0]}; fix it, or regenerate or skip"))
            self._state("awaiting_code", "fix the edited code, or regenerate or skip")
            decision = self.policy.review_code(self._task_id, attempt, code, list(planned.problems))
        # The record keeps both: code.py is what ran, generated.py what the planner wrote.
        self.emit(ev.Notice(self._task_id, attempt, "info", "the code was edited before running"))
        if self.recorder is not None:
            self.recorder.write_attempt_file(self._task_id, attempt, "generated.py", generated.code)
            self.recorder.write_attempt_file(self._task_id, attempt, "code.py", code)
        return "approve", code, planned

    def _decompose(self, proposal: TaskProposal, shown: list[Any], library: list[Any]) -> Any:
        """The task's sub-goals (rvlab.agents.decompose) for the planner; shown and recorded. Learned skills
        that cover a sub-goal are preferred in its call: the retrieved ones first."""
        from rvlab.agents.decompose import decompose

        learned = [s for s in shown + library if getattr(getattr(s, "provenance", None), "source", "") == "learned"]
        decomposition = decompose(proposal.checks, self.world.observation(), learned)
        self._decomposition = decomposition
        if decomposition.subgoals or decomposition.notes:
            data = decomposition.to_dict()
            self.emit(ev.DecompositionReady(self._task_id, 0, data))
            if self.recorder is not None:
                self.recorder.write_attempt_file(self._task_id, 0, "decomposition.json", data)
        return decomposition

    def _execute_and_judge(self, proposal: TaskProposal, planned: Any, code: str, stats: TaskStats,
                           feedback: list[str], attempt: int) -> bool:
        """Run one attempt and judge it; True when the task is finished (success, or a person accepted)."""
        self._state("executing", f"running {planned.name} in the sandbox")
        self.emit(ev.ExecutionStarted(self._task_id, attempt, planned.name))
        remove_listener = None
        if self.frame_interval_s:
            remove_listener = self.world.add_listener(
                lambda w: self.emit(ev.Frame(self._task_id, attempt, w.observation())), self.frame_interval_s)
        try:
            result = self.runner.run(code, {}, planned.name,
                                     on_log=lambda line: self.emit(ev.LogLine(self._task_id, attempt, line)))
        finally:
            if remove_listener is not None:
                remove_listener()
        result_dict = result.to_dict() if hasattr(result, "to_dict") else dict(result)
        stats.exec_wall_s += float(result_dict.get("wall_time_s") or 0.0)
        stats.exec_sim_s += float(result_dict.get("sim_time_s") or 0.0)
        self.emit(ev.ExecutionFinished(self._task_id, attempt, result_dict))
        self._frame()  # the sandbox restored the world on a failed ending: show what is there now
        if self.recorder is not None:
            self.recorder.write_attempt_file(self._task_id, attempt, "result.json", result_dict)
        self._check_cancel()

        stopped = result_dict.get("ended") == "stopped"
        self._state("judging", "not judged: the attempt was stopped" if stopped else
                    "programmatic checks and the LLM critic")
        pre, post = result_dict.get("pre"), result_dict.get("post")
        # Checks run even when the skill raised or returned false: they report what actually happened. Not
        # after a stop: the world was put back, so neither judge would see what the person saw.
        check_results = checks_mod.evaluate_all(proposal.checks, pre, post) if pre and post and not stopped else []
        critic_verdict = None
        if not stopped and (self.settings.loop.critic == "always" or not check_results):
            critic = self.critic.judge(proposal, pre, post, code, result_dict, on_token=self._token("critic"))
            self._called(stats, critic.call)
            critic_verdict = critic.verdict
        verdict = decide(check_results, critic_verdict, self.settings.loop.verdict_policy,
                         critic_asked=critic_verdict is not None or self.settings.loop.critic == "always")
        success = verdict.success and bool(result_dict.get("ok"))
        if stopped:
            reason = "you stopped the attempt, so it was not judged; the world was restored"
        elif result_dict.get("ok"):
            reason = verdict.reason
        elif result_dict.get("ended") == "returned":
            reason = f"run() returned {result_dict.get('returned')!r} (the skill reports failure); {verdict.reason}"
        else:
            reason = f"the skill did not finish (ended: {result_dict.get('ended')}); {verdict.reason}"
        verdict_dict = {"success": success, "checks": [r.to_dict() for r in check_results],
                        "checks_passed": verdict.checks_passed,
                        "critic": critic_verdict.to_dict() if critic_verdict is not None else None,
                        "critic_success": verdict.critic_success, "agreement": verdict.agreement,
                        "policy": verdict.policy, "reason": reason, "execution_ok": bool(result_dict.get("ok"))}
        if self._decomposition is not None and self._decomposition.subgoals and check_results:
            verdict_dict["subgoals"] = self._decomposition.status(check_results)
        stats.checks_passed, stats.critic_success = verdict.checks_passed, verdict.critic_success
        if verdict.agreement is False:
            stats.disagreements += 1
        self.emit(ev.VerdictReady(self._task_id, attempt, verdict_dict))
        if self.recorder is not None:
            self.recorder.write_attempt_file(self._task_id, attempt, "verdict.json", verdict_dict)
        self._state("awaiting_verdict", "accept, reject, override or retry")
        decision = self.policy.review_verdict(self._task_id, attempt, verdict_dict)
        if decision.action == "stop":
            self._stop_requested()
        if decision.action == "override":
            success = bool(decision.success)
        elif decision.action == "reject":
            success = False
        elif decision.action == "retry":
            success = False
        if decision.action != "accept":
            if self.recorder is not None:
                self.recorder.write_attempt_file(self._task_id, attempt, "decision.json",
                                                 {"action": decision.action, "success": success,
                                                  "note": decision.note})
            self.emit(ev.Notice(self._task_id, attempt, "info",
                                f"verdict {decision.action}: the attempt counts as "
                                f"{'success' if success else 'failure'}"))
        for callee in getattr(planned, "calls", []) or []:
            try:
                self.library.record_use(callee, success)
            except Exception:
                pass
        if success:
            stats.success = True
            stats.first_attempt_success = attempt == 1
            stats.ended, stats.failure = "success", ""
            self._store(proposal, planned, code, verdict_dict, stats)
            return True
        stats.ended, stats.failure = "failed", reason
        if decision.action == "reject" and attempt >= self.settings.loop.retries:
            return True
        self._state("reflecting", "analysing the failure for the next attempt")
        reflection = None
        checks_all_passed = bool(check_results) and all(r.passed for r in check_results)
        skip_reflection = self.settings.loop.reflection == "when_checks_fail" and checks_all_passed
        if attempt < self.settings.loop.retries and not skip_reflection:
            refl = self.reflector.reflect(proposal, code, result_dict, check_results,
                                          on_token=self._token("reflection"))
            if refl.call is not None:
                self._called(stats, refl.call)
            reflection = refl.reflection
            self.emit(ev.ReflectionReady(self._task_id, attempt, reflection.to_dict()))
        # The judge that decided is the one fed back: with checks, their numbers (the 1.5B critic contradicted
        # them in most attempts, e.g. "not at the target" for a cube 1 mm away); without checks, the critic.
        feedback.append(format_feedback(attempt, result=result_dict, check_results=check_results,
                                        reflection=reflection, critic=None if check_results else critic_verdict))
        return False

    def _store(self, proposal: TaskProposal, planned: Any, code: str, verdict: dict[str, Any],
               stats: TaskStats) -> None:
        if not self.settings.loop.store:
            self.emit(ev.Notice(self._task_id, self._attempt, "info", "verified; not stored (loop.store = false)"))
            return
        if self._same_as_library_skill(code, stats):
            return
        naming_decision = self._naming(proposal, planned, code)
        self._state("awaiting_store", "store the verified skill (name and description editable)")
        decision = self.policy.review_store(self._task_id, naming_decision.name, naming_decision.description)
        if decision.action != "store":
            return
        self._state("storing", f"storing {decision.name or naming_decision.name}")
        source = naming.set_metadata(code, decision.name or naming_decision.name,
                              decision.description or naming_decision.description, decision.tags or None)
        critic = verdict.get("critic") or {}
        extra: dict[str, Any] = {"run_id": self.run_id, "task_description": proposal.description,
                                 "learned_task": proposal.to_dict()}
        if (decision.name or naming_decision.name) != planned.name or naming_decision.redescribed:
            extra.update({"proposed_name": planned.name, "proposed_description": planned.description,
                          "renamed_because": naming_decision.renamed})
        provenance = {"source": "learned", "task": proposal.name, "verdict": "success" if verdict["success"] else "failure",
                      "confidence": critic.get("confidence"), "checks": verdict.get("checks", []),
                      "scene": self.settings.sim.scene, "seed": self.settings.sim.seed,
                      "model": self.models().get("planner"), "backend": self.llm.name, "extra": extra}
        kept = None  # the skill exactly as stored: what `skills doctor` restores from, and kept if the store fails
        if self.recorder is not None:
            kept = self.recorder.write_attempt_file(self._task_id, self._attempt, "skill.py", source)
        try:
            record = self.library.add(source, provenance)
        except Exception as exc:
            from rvlab.runs.recorder import unstored_line

            stats.unstored = unstored_line(exc, kept, getattr(self.library, "root", None), self.settings.sim.scene,
                                           self.settings.sim.seed)
            self.emit(ev.Notice(self._task_id, self._attempt, "error", stats.unstored))
            return
        stats.skill = record.ref
        if naming_decision.renamed:
            self.emit(ev.Notice(self._task_id, self._attempt, "info",
                                f"stored as {record.name!r}: {naming_decision.renamed} (kept in its provenance)"))
        self.emit(ev.SkillStored(self._task_id, self._attempt, record.name, record.version))

    def _same_as_library_skill(self, code: str, stats: TaskStats) -> bool:
        """One skill per behaviour (rvlab.library.sameness): a verified skill that is a library skill with other
        defaults is not stored; the task counts as solved by that skill, and the decision is recorded."""
        from rvlab.library.sameness import same_behaviour

        try:
            same = same_behaviour(self.library, code)
        except Exception:  # a library that cannot be read is reported when storing; no match then
            return False
        if same is None:
            return False
        stats.skill, stats.same_as = same.ref, same.ref
        reason = (f"verified; not stored: it does what {same.ref} does (same calls and parameters, only the defaults "
                  f"differ), so the task counts as solved by {same.ref}")
        self.emit(ev.Notice(self._task_id, self._attempt, "info", reason))
        if self.recorder is not None:
            self.recorder.write_attempt_file(self._task_id, self._attempt, "store_decision.json",
                                             {"decision": "not_stored", "same_as": same.ref, "reason": reason})
        return True

    def _naming(self, proposal: TaskProposal, planned: Any, code: str) -> naming.NamingDecision:
        """The generic name and description the skill is stored under (rvlab.library.naming)."""
        obs = self.world.observation()
        objects = obs.get("objects") or {}
        existing: dict[str, list[str] | None] = {}
        for record in self._library_summary():
            info = SkillInfo.from_any(record)
            existing[info.name] = None if info.accepts_any_kwargs else list(info.params)
        kinds = [str(c.get("check")) for c in proposal.checks]
        return naming.decide_naming(
            planned.name, planned.description, params=naming.run_keywords(code), calls=list(planned.calls or []),
            check_kinds=kinds, moved=checks_mod.moved_objects(proposal.checks),
            shapes={n: str(o.get("shape", "box")) for n, o in objects.items()},
            object_names=list(objects), colours=sorted({str(o.get("color")) for o in objects.values() if o.get("color")}),
            task_name=proposal.name, existing_params=existing)


# --- wiring ----------------------------------------------------------------------------------------------


@dataclass
class Session:
    """Everything one run needs, built from settings; `close()` releases the simulator, worker and library."""

    settings: Settings
    loop: LearningLoop
    world: Any
    runner: Any
    library: Any
    llm: Any
    recorder: Any

    def close(self) -> None:
        world, runner = self.loop.world, self.loop.runner  # a given task in another scene replaced them
        for closer in (getattr(runner, "close", None), getattr(self.library, "close", None),
                       getattr(self.recorder, "close", None), getattr(world, "close", None)):
            if closer is not None:
                try:
                    closer()
                except Exception:
                    pass


def build_session(settings: Settings, emit: Emit, policy: ApprovalPolicy, *, notify: Callable[[str], None] | None = None,
                  record_run: bool = True, frame_interval_s: float | None = None, run_dir: Path | None = None,
                  ) -> Session:
    """Wire world, sandbox, library, LLM backend and run recorder for one session."""
    from rvlab.agents.llm import make_backend
    from rvlab.library.store import SkillLibrary
    from rvlab.runs.recorder import RunRecorder
    from rvlab.sandbox.runner import SandboxRunner
    from rvlab.sim.world import World

    say = notify or (lambda text: None)
    llm = make_backend(settings, say)
    library = SkillLibrary.from_settings(settings)
    world = runner = None
    try:
        world = World(settings.sim.scene, seed=settings.sim.seed, speed=settings.sim.speed,
                      realtime=settings.sim.realtime)
        runner = SandboxRunner(world, settings.sandbox, library)
        recorder = None
        if record_run:
            if run_dir is not None:
                recorder = RunRecorder(run_dir.parent, run_dir.name, resume=True)
            else:
                recorder = RunRecorder(settings.runs_dir)
            recorder.write_settings({"settings": settings.to_dict(), "backend": llm.name,
                                     "backend_description": llm.describe(), "scene": settings.sim.scene,
                                     "seed": settings.sim.seed})
    except Exception:
        for thing in (runner, library, world):
            if thing is not None:
                thing.close()
        raise
    loop = LearningLoop(settings, llm=llm, world=world, runner=runner, library=library, policy=policy, emit=emit,
                        recorder=recorder, frame_interval_s=frame_interval_s)
    loop.given = _given_tasks(settings, run_dir)

    def switch_world(scene: str, seed: int | None) -> None:
        """A given task in another scene: a new world and sandbox runner (the library stays)."""
        new_world = World(scene, seed=seed, speed=settings.sim.speed, realtime=settings.sim.realtime)
        try:
            new_runner = SandboxRunner(new_world, settings.sandbox, library)
        except Exception:
            new_world.close()
            raise
        old_world, old_runner = loop.world, loop.runner
        loop.world, loop.runner = new_world, new_runner
        session.world, session.runner = new_world, new_runner
        old_runner.close()
        old_world.close()

    loop.switch_world = switch_world
    session = Session(settings, loop, world, runner, library, llm, recorder)
    return session


def _given_tasks(settings: Settings, run_dir: Path | None) -> list[Any] | None:
    """The tasks a person gave: a resumed run's own record first (the task file may have changed), else
    `loop.task_file`; None when the curriculum proposes."""
    from rvlab.tasks.taskfile import TaskSpec, load_task_file

    recorded = run_dir / "tasks.json" if run_dir is not None else None
    if recorded is not None and recorded.is_file():
        import json

        return [TaskSpec.from_dict(t) for t in json.loads(recorded.read_text(encoding="utf-8"))["tasks"]]
    if settings.loop.task_file:
        return load_task_file(settings.loop.task_file).tasks
    return None
