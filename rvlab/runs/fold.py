"""The events of a run directory folded into tasks and attempts: what happened, and where it stopped.

Why a fold over `events.jsonl` rather than trusting `summary.json`: the summary is written after each
task, the events as they happen, so after a crash only the events know about the task that was running
(its proposal, the LLM calls it already paid for, which attempts got a verdict). Skipped tasks emit no
`task_finished`, so the summary's task list is merged in for them.

An attempt is *complete* when its outcome is recorded: the code was rejected before running, or a
verdict came back (and, for a success, the skill was stored). Anything less is half-finished and is
re-run from the start by a resume.

One fold for every reader: `EventFold.add(event)` takes the events one at a time, so the lab's Runs screen
(rvlab.tui.history, fed live or from `events.jsonl`) and `rvlab report` / resume (`fold_run`) read a run the
same way; what one shows, the other does too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rvlab.runs.rundir import RunDir

# Events carrying a task id that do not mean the task started (run_started names the *next* task).
_NOT_TASK_ACTIVITY = {"run_started", "run_finished"}


@dataclass
class AttemptRecord:
    attempt: int
    code: str | None = None
    problems: list[str] = field(default_factory=list)
    started: bool = False  # execution_started seen
    result: dict[str, Any] | None = None
    verdict: dict[str, Any] | None = None
    reflection: dict[str, Any] | None = None
    stored: tuple[str, int] | None = None  # (name, version) of the skill stored from this attempt
    reused: str = ""  # direct reuse (code_ready.reused): the library skill(s) its code called, no planner call
    logs: list[str] = field(default_factory=list)  # the skill's log lines as they came (log_line)

    @property
    def invalid(self) -> bool:
        return bool(self.problems) and not self.started

    @property
    def success(self) -> bool:
        return bool(self.verdict and self.verdict.get("success"))

    def failure(self) -> str:
        """One line on why this attempt failed, from what its events recorded ("" if it did not fail).

        For run directories older than the summary's `failure` field; newer ones carry the loop's own line."""
        if self.invalid:
            more = f" (+{len(self.problems) - 1} more)" if len(self.problems) > 1 else ""
            return f"rejected before running: {self.problems[0]}{more}"
        if self.success:
            return ""
        verdict = self.verdict or {}
        failed = [c for c in verdict.get("checks") or [] if isinstance(c, dict) and not c.get("passed")]
        if failed:
            return "failed checks: " + "; ".join(str(c.get("detail") or c.get("name") or "?") for c in failed)
        error = (self.result or {}).get("error")
        if isinstance(error, dict) and (error.get("type") or error.get("message")):
            return f"error: {error.get('type') or 'Error'}: {error.get('message') or ''}".rstrip(": ")
        return str(verdict.get("reason") or ("no verdict" if self.started else "not run"))

    @property
    def complete(self) -> bool:
        if self.invalid:
            return True
        if self.verdict is None:
            return False
        return self.stored is not None if self.success else True


@dataclass
class TaskRecord:
    """Everything the events say about one task id."""

    task_id: int
    proposal: dict[str, Any] | None = None  # the last proposal_ready
    approved: dict[str, Any] | None = None  # the task that was approved (task.json, else inferred)
    attempts: dict[int, AttemptRecord] = field(default_factory=dict)
    llm_calls: list[dict[str, Any]] = field(default_factory=list)
    executions: list[dict[str, Any]] = field(default_factory=list)  # every result, re-runs included
    verdicts: list[dict[str, Any]] = field(default_factory=list)  # every verdict, re-runs included
    finished: dict[str, Any] | None = None  # the TaskStats dict, when the task finished
    past_proposal: bool = False  # some event shows the loop went past proposal approval

    def completed_attempts(self) -> list[AttemptRecord]:
        """Attempts 1..m, all complete: the prefix a resume keeps."""
        out = []
        n = 1
        while n in self.attempts and self.attempts[n].complete:
            out.append(self.attempts[n])
            n += 1
        return out

    def failure(self) -> str:
        """Why the task failed: the failure of its last attempt ("" when it had none)."""
        return self.attempts[max(self.attempts)].failure() if self.attempts else ""

    def spent(self) -> dict[str, Any]:
        """What the task has cost so far (every call and execution, also of attempts to be re-run)."""
        return {
            "llm_calls": len(self.llm_calls),
            "prompt_tokens": sum(int(c.get("prompt_tokens") or 0) for c in self.llm_calls),
            "completion_tokens": sum(int(c.get("completion_tokens") or 0) for c in self.llm_calls),
            "llm_latency_s": sum(float(c.get("latency_s") or 0.0) for c in self.llm_calls),
            "exec_wall_s": sum(float(r.get("wall_time_s") or 0.0) for r in self.executions),
            "exec_sim_s": sum(float(r.get("sim_time_s") or 0.0) for r in self.executions),
            "disagreements": sum(1 for v in self.verdicts if v.get("agreement") is False),
        }


@dataclass
class RunFold:
    records: dict[int, TaskRecord]
    tasks: list[dict[str, Any]]  # finished tasks as TaskStats dicts, in task-id order (skipped included)
    pending: TaskRecord | None  # the task that was running when the run stopped
    next_task_id: int

    @property
    def verdicts(self) -> list[dict[str, Any]]:
        return [v for tid in sorted(self.records) for v in self.records[tid].verdicts]

    @property
    def llm_calls(self) -> list[dict[str, Any]]:
        return [c for tid in sorted(self.records) for c in self.records[tid].llm_calls]


def _interrupted_stats(record: TaskRecord) -> dict[str, Any]:
    """A task that stopped without a result and is not the one to resume: shown as skipped."""
    name = (record.approved or record.proposal or {}).get("name") or "(interrupted)"
    return {"task_id": record.task_id, "name": name, "difficulty": int((record.proposal or {}).get("difficulty", 0)),
            "success": False, "attempts": len(record.completed_attempts()), "first_attempt_success": False,
            **{k: (round(v, 3) if isinstance(v, float) else v) for k, v in record.spent().items()},
            "checks_passed": None, "critic_success": None, "skill": None, "skipped": True, "ended": "interrupted"}


class EventFold:
    """The events folded one at a time into task records (`add`), for a live run and a recorded one alike."""

    def __init__(self) -> None:
        self.records: dict[int, TaskRecord] = {}
        self.started_ids: set[int] = set()
        self.next_from_start = 0

    def record(self, task_id: int) -> TaskRecord:
        if task_id not in self.records:
            self.records[task_id] = TaskRecord(task_id)
        return self.records[task_id]

    def add(self, event: dict[str, Any]) -> None:
        kind = event.get("kind")
        task_id = event.get("task_id")
        if not isinstance(task_id, int):
            return
        attempt = int(event.get("attempt") or 0)
        if kind == "run_started":
            self.next_from_start = max(self.next_from_start, task_id)
        if kind in _NOT_TASK_ACTIVITY or (kind == "state_changed" and event.get("state") in ("finished", "cancelled")):
            return
        self.started_ids.add(task_id)
        r = self.record(task_id)
        if attempt >= 1 or (kind == "state_changed" and event.get("state") == "retrieving"):
            r.past_proposal = True
        if kind == "proposal_ready":
            r.proposal = event.get("proposal")
        elif kind == "llm_called":
            r.llm_calls.append(event)
        elif kind == "code_ready":  # a new (or regenerated, or re-run) attempt: forget what came before
            r.attempts[attempt] = AttemptRecord(attempt, code=event.get("code"),
                                                problems=list(event.get("problems") or []),
                                                reused=str(event.get("reused") or ""))
        elif kind in ("execution_started", "execution_finished", "verdict_ready", "reflection_ready", "skill_stored",
                      "log_line"):
            a = r.attempts.setdefault(attempt, AttemptRecord(attempt))
            if kind == "execution_started":
                a.started = True
            elif kind == "execution_finished":
                a.started = True
                a.result = event.get("result") or {}
                r.executions.append(a.result)
            elif kind == "verdict_ready":
                a.verdict = event.get("verdict") or {}
                r.verdicts.append(a.verdict)
            elif kind == "reflection_ready":
                a.reflection = event.get("reflection")
            elif kind == "log_line":
                a.logs.append(str(event.get("text", "")))
            else:
                a.stored = (str(event.get("name")), int(event.get("version") or 0))
        elif kind == "task_finished":
            r.finished = dict(event.get("summary") or {})

    def result(self, run: RunDir) -> RunFold:
        """The fold of a whole run directory: the approved tasks (task.json), the summary's skipped tasks, the task
        that was running and the next task id."""
        records = self.records
        for task_id, r in records.items():
            approved = run.attempt_json(task_id, 0, "task.json")
            if isinstance(approved, dict) and approved.get("name"):
                r.approved = approved
            elif r.past_proposal and r.proposal:
                r.approved = r.proposal

        finished: dict[int, dict[str, Any]] = {tid: r.finished for tid, r in records.items() if r.finished}
        for task in (run.summary or {}).get("tasks") or []:
            if isinstance(task, dict) and isinstance(task.get("task_id"), int):
                finished.setdefault(task["task_id"], task)
        unfinished = sorted(tid for tid in self.started_ids if tid not in finished)
        pending = records[unfinished[-1]] if unfinished else None
        for tid in unfinished[:-1]:  # only the last task can be running; an earlier one was dropped mid-way
            finished[tid] = _interrupted_stats(records[tid])
        known = set(finished) | self.started_ids
        if pending is not None:
            next_task_id = pending.task_id
        else:
            next_task_id = max(known) + 1 if known else self.next_from_start
        return RunFold(records=records, tasks=[finished[tid] for tid in sorted(finished)], pending=pending,
                       next_task_id=next_task_id)


def fold_run(run: RunDir) -> RunFold:
    fold = EventFold()
    for event in run.events:
        fold.add(event)
    return fold.result(run)
