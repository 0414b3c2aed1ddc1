"""`--resume RUN_DIR`: continue a session from its run directory.

What carries over: the settings the run used (its scene, seed, backend and models; flags given now
override them), the library (it is on disk), the finished tasks with their counters, the curriculum's
memory of completed and failed tasks, and the task that was running. That task is re-entered with its
approved proposal, the LLM calls and executions it already paid for, and the feedback of its completed
attempts; its half-finished attempt (no recorded outcome) is re-run from the start under the same number.

`--tasks N` (or the run's own `loop.tasks`) is the session's total: a resume runs what is left of it.
The scene itself is not carried over: every attempt starts from the scene's reset (the default
`scene_reset = per_attempt`); with `carry_over` a resumed session starts from the reset layout.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from rvlab.agents.llm.timing import LLMTime
from rvlab.config import ConfigError, Settings, load_settings
from rvlab.config import flatten as _flatten
from rvlab.loop import CurriculumMemory, ResumePoint, TaskStats
from rvlab.loop.recorder import read_jsonl
from rvlab.runs.fold import AttemptRecord, TaskRecord, fold_run
from rvlab.runs.rundir import RunDir

SECRET_KEYS = ("llm.openai_api_key", "library.qdrant_api_key")
"""Masked as `***` in settings.json; a resume takes them from the current settings."""

BACKENDS = ("ollama", "openai", "replay", "scripted")


class ResumeError(ValueError):
    """The run directory cannot be continued (no recorded settings, or settings this version rejects)."""


def _current_value(settings: Settings | None, dotted: str) -> Any:
    node: Any = settings
    for part in dotted.split("."):
        node = getattr(node, part, None)
    return node


def resumed_settings(run: RunDir, current: Settings | None = None,
                     overrides: Mapping[str, Any] | None = None) -> Settings:
    """The run's recorded settings, with `overrides` (dotted keys; None means not given) on top.

    The environment and rvlab.toml are deliberately not layered in again: the run records what it used.
    A run that started with `llm.backend = auto` resumes on the backend `auto` chose then.
    """
    stored = run.settings.get("settings")
    if not isinstance(stored, dict):
        raise ResumeError(f"{run.path}: settings.json is missing or unreadable, so how the run was configured is "
                          f"unknown; start a new run instead")
    layers = _flatten(stored)
    for key in SECRET_KEYS:
        if layers.get(key) == "***":
            layers[key] = _current_value(current, key) or ""
    if layers.get("llm.backend") == "auto" and run.settings.get("backend") in BACKENDS:
        layers["llm.backend"] = run.settings["backend"]
    layers.update({k: v for k, v in (overrides or {}).items() if v is not None})
    if layers.get("llm.record"):
        layers["llm.record"] = str(continued_recording(Path(str(layers["llm.record"])).expanduser()))
    try:
        return load_settings(layers, environ={}, path=Path(os.devnull))
    except ConfigError as exc:
        raise ResumeError(f"{run.path}: the recorded settings are not valid now: {exc}") from None


def continued_recording(path: Path) -> Path:
    """Where a resumed run records its LLM exchanges: `path` while nothing is there yet, else the first free
    `<stem>.resumed-N.jsonl` beside it. Why: a recorder starts its file anew, and the exchanges before the
    stop are the run's too (a replay plays the first file up to the stop, then the resume from the next)."""
    if not path.exists() or path.stat().st_size == 0:
        return path
    n = 1
    while (candidate := path.with_name(f"{path.stem}.resumed-{n}{path.suffix}")).exists():
        n += 1
    return candidate


def _task_stats(data: Mapping[str, Any]) -> TaskStats:
    names = {f.name for f in dataclasses.fields(TaskStats)}
    return TaskStats(**{k: v for k, v in data.items() if k in names})


def _feedback(attempt: AttemptRecord) -> str:
    """The planner feedback the loop gave after this failed attempt, rebuilt from its recorded outcome."""
    from rvlab.goals.vocabulary import CheckResult
    from rvlab.agents.critic import CriticVerdict
    from rvlab.agents.reflection import Reflection, format_feedback

    if attempt.invalid:
        return format_feedback(attempt.attempt, problems=attempt.problems)
    verdict = attempt.verdict or {}
    checks = [CheckResult(name=str(c.get("name", "")), passed=bool(c.get("passed")), detail=str(c.get("detail", "")),
                          measured=dict(c.get("measured") or {}), check=dict(c.get("check") or {}))
              for c in verdict.get("checks") or [] if isinstance(c, Mapping)]
    r = attempt.reflection or None
    reflection = Reflection(analysis=str(r.get("analysis", "")), root_cause=str(r.get("root_cause", "")),
                            suggested_fixes=list(r.get("suggested_fixes") or []),
                            parsed=bool(r.get("parsed", True))) if r else None
    c = verdict.get("critic") or None
    critic = CriticVerdict(success=bool(c.get("success")), reasoning=str(c.get("reasoning", "")),
                           confidence=float(c.get("confidence") or 0.0),
                           parsed=bool(c.get("parsed", True))) if c else None
    return format_feedback(attempt.attempt, result=attempt.result, check_results=checks, reflection=reflection,
                           critic=critic)


def resume_point(record: TaskRecord, retries: int) -> ResumePoint:
    """Where the interrupted task stands: what it spent, what its completed attempts decided and taught."""
    task = record.approved or record.proposal or {}
    stats = TaskStats(record.task_id, str(task.get("name", "")), difficulty=int(task.get("difficulty", 0) or 0))
    for key, value in record.spent().items():
        setattr(stats, key, value)
    if record.approved is None:  # never approved: propose again (the calls already made stay counted)
        return ResumePoint(record.task_id, stats)
    done = record.completed_attempts()
    stats.attempts = len(done)
    judged = [a for a in done if a.verdict is not None]
    if judged:
        stats.checks_passed = judged[-1].verdict.get("checks_passed")
        stats.critic_success = judged[-1].verdict.get("critic_success")
    last = done[-1] if done else None
    decided = False
    if last is not None and last.success:
        assert last.stored is not None  # a success is complete only once stored
        stats.success, stats.first_attempt_success, stats.ended = True, last.attempt == 1, "success"
        stats.skill = f"{last.stored[0]}@{last.stored[1]}"
        decided = True
    elif last is not None:
        stats.ended = "invalid_code" if last.invalid else "failed"
        decided = len(done) >= retries + (1 if done[0].reused else 0)  # direct reuse comes on top of the retries
    if done and done[0].reused:
        stats.reused = done[0].reused
    return ResumePoint(record.task_id, stats, proposal=dict(record.approved), next_attempt=len(done) + 1,
                       feedback=[_feedback(a) for a in done if not a.success], decided=decided,
                       reused_first=bool(done and done[0].reused))


@dataclass
class ResumePlan:
    """What a resumed loop starts from; `apply` seeds a freshly built loop with it."""

    run_dir: Path
    tasks: list[TaskStats]
    memory: CurriculumMemory
    next_task_id: int
    point: ResumePoint | None
    total_tasks: int
    wall_offset_s: float
    recording: str = ""  # where the resumed run records its LLM exchanges (continued_recording), "" for none

    @property
    def remaining(self) -> int:
        """Loop iterations left: the session's total minus the tasks already finished (the interrupted
        task, when there is one, is the first of them)."""
        return max(0, self.total_tasks - len(self.tasks))

    def apply(self, loop: Any) -> None:
        loop.resume_from(self.tasks, self.memory, self.next_task_id, self.point, self.wall_offset_s,
                         LLMTime().add_records(read_jsonl(Path(self.run_dir) / "llm.jsonl")))

    def describe(self) -> str:
        done = [t for t in self.tasks if not t.skipped]
        parts = [f"resuming {self.run_dir}: {len(self.tasks)} of {self.total_tasks} tasks finished "
                 f"({sum(t.success for t in done)} succeeded)"]
        if self.point is not None:
            name = self.point.stats.name or "(not yet approved)"
            if self.point.proposal is None:
                parts.append(f"task {self.point.task_id + 1} {name!r} is proposed again")
            elif self.point.decided:
                parts.append(f"task {self.point.task_id + 1} {name!r} has its outcome recorded")
            else:
                parts.append(f"task {self.point.task_id + 1} {name!r} re-runs attempt {self.point.next_attempt}")
        if self.recording:
            parts.append(f"LLM exchanges recorded to {self.recording}")
        parts.append(f"{self.remaining} task(s) to run" if self.remaining else
                     "nothing left to run (pass --tasks N for a larger total)")
        return "; ".join(parts)


def plan_resume(run: RunDir, settings: Settings) -> ResumePlan:
    fold = fold_run(run)
    tasks = [_task_stats(t) for t in fold.tasks]
    memory = CurriculumMemory()
    for t in tasks:
        if t.skipped:
            continue
        record = fold.records.get(t.task_id)
        task = (record.approved or record.proposal or {}) if record is not None else {}
        if t.success:
            memory.completed.append(t.name)
            memory.completed_tasks.append({"name": t.name, "description": str(task.get("description", "")),
                                           "difficulty": t.difficulty})
        else:
            memory.failed.append({"name": t.name, "description": str(task.get("description", "")),
                                  "reason": t.ended})
    point = resume_point(fold.pending, settings.loop.retries) if fold.pending is not None else None
    return ResumePlan(run_dir=run.path, tasks=tasks, memory=memory, next_task_id=fold.next_task_id, point=point,
                      total_tasks=settings.loop.tasks, wall_offset_s=round(sum(run.segment_durations()), 3),
                      recording=settings.llm.record)


def open_resumed_session(run_dir: Path | str, emit: Callable[[Any], None], policy: Any, *,
                         current: Settings | None = None, overrides: Mapping[str, Any] | None = None,
                         notify: Callable[[str], None] | None = None,
                         frame_interval_s: float | None = None) -> tuple[Any, ResumePlan]:
    """Build a session that appends to `run_dir` and whose loop continues where the run stopped.

    For `--auto` and the lab alike: run `session.loop.run(plan.remaining)` next.
    """
    from rvlab.loop import build_session

    run = RunDir.load(Path(run_dir).expanduser())
    if not run.events and not run.settings:
        raise ResumeError(f"{run.path}: empty run directory (no events.jsonl, no settings.json)")
    settings = resumed_settings(run, current, overrides)
    plan = plan_resume(run, settings)
    session = build_session(settings, emit, policy, notify=notify, frame_interval_s=frame_interval_s,
                            run_dir=run.path)
    plan.apply(session.loop)
    return session, plan
