"""Runs as the lab's Runs screen shows them: a view over the one fold of a run's events (rvlab.runs.fold.EventFold,
the fold `rvlab report` and resume read too), live or from `events.jsonl`.

Why a view and not a fold of its own: two folds of the same events drifted (an event one showed, the other
lost). `RunHistory.add(event_dict)` hands every event to the fold; `tasks` builds the rows the screen shows from
the fold's records each time it is read. Plain Python (no textual): `load_run(dir)` for a past run,
`list_runs(runs_dir)` for the run directories, newest first.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rvlab.loop.recorder import read_jsonl
from rvlab.runs.fold import AttemptRecord, EventFold, TaskRecord


def task_number(task_id: int) -> int:
    """The number a person sees for a task: the loop counts from 0, people (and `--auto`) from 1."""
    return task_id + 1


@dataclass
class AttemptRow:
    task_id: int
    attempt: int
    code: str = ""
    problems: list[str] = field(default_factory=list)
    prompt_tokens: int = 0
    completion_tokens: int = 0
    llm_latency_s: float = 0.0
    llm_calls: int = 0
    exec_wall_s: float | None = None
    sim_time_s: float | None = None
    ended: str = ""
    error: dict[str, Any] | None = None
    logs: list[str] = field(default_factory=list)
    verdict: dict[str, Any] | None = None
    reflection: dict[str, Any] | None = None

    @property
    def tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens

    @property
    def success(self) -> bool | None:
        return None if self.verdict is None else bool(self.verdict.get("success"))


@dataclass
class TaskRow:
    task_id: int
    name: str = ""
    description: str = ""
    difficulty: int | None = None
    proposal: dict[str, Any] = field(default_factory=dict)
    attempts: dict[int, AttemptRow] = field(default_factory=dict)
    prompt_tokens: int = 0  # every LLM call of the task, the curriculum's included
    completion_tokens: int = 0
    llm_latency_s: float = 0.0
    summary: dict[str, Any] | None = None
    stored: str = ""

    @property
    def tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens

    @property
    def success(self) -> bool | None:
        if self.summary is not None and "success" in self.summary:
            return bool(self.summary["success"])
        verdicts = [a.success for a in self.attempts.values() if a.success is not None]
        return any(verdicts) if verdicts else None

    @property
    def exec_wall_s(self) -> float:
        return sum(a.exec_wall_s or 0.0 for a in self.attempts.values())


def _calls_of(record: TaskRecord, attempt: int) -> list[dict[str, Any]]:
    return [c for c in record.llm_calls if int(c.get("attempt") or 0) == attempt]


def _attempt_numbers(record: TaskRecord) -> list[int]:
    """The attempts the fold holds, and those an LLM call was made for (a planner call whose code never came)."""
    called = {int(c.get("attempt") or 0) for c in record.llm_calls}
    return sorted(set(record.attempts) | {n for n in called if n > 0})


def attempt_row(record: TaskRecord, n: int) -> AttemptRow:
    """One attempt as the screen shows it: the fold's record and the LLM calls made for it."""
    a = record.attempts.get(n) or AttemptRecord(n)
    calls = _calls_of(record, n)
    result = a.result or {}
    logs = list(a.logs) or [str(x) for x in result.get("logs") or []]
    return AttemptRow(record.task_id, n, code=str(a.code or ""), problems=list(a.problems),
                      prompt_tokens=sum(int(c.get("prompt_tokens") or 0) for c in calls),
                      completion_tokens=sum(int(c.get("completion_tokens") or 0) for c in calls),
                      llm_latency_s=sum(float(c.get("latency_s") or 0.0) for c in calls), llm_calls=len(calls),
                      exec_wall_s=result.get("wall_time_s") if a.result is not None else None,
                      sim_time_s=result.get("sim_time_s") if a.result is not None else None,
                      ended=str(result.get("ended", "")), error=result.get("error"), logs=logs, verdict=a.verdict,
                      reflection=a.reflection)


def task_row(record: TaskRecord) -> TaskRow:
    """One task as the screen shows it. Its name: the loop's own once it finished (not skipped), else the task
    as approved (a person's typed or edited task replaces the proposal), else the proposal's."""
    proposal = dict(record.approved or record.proposal or {})
    approved, proposed = record.approved or {}, record.proposal or {}
    finished = record.finished
    name = str(approved.get("name") or proposed.get("name") or "")
    if finished and finished.get("name") and not finished.get("skipped"):
        name = str(finished["name"])
    stored = [a.stored for _, a in sorted(record.attempts.items()) if a.stored is not None]
    spent = record.spent()
    return TaskRow(record.task_id, name=name,
                   description=str(approved.get("description") or proposed.get("description") or ""),
                   difficulty=approved.get("difficulty", proposed.get("difficulty")), proposal=proposal,
                   attempts={n: attempt_row(record, n) for n in _attempt_numbers(record)},
                   prompt_tokens=spent["prompt_tokens"], completion_tokens=spent["completion_tokens"],
                   llm_latency_s=spent["llm_latency_s"], summary=finished,
                   stored=f"{stored[-1][0]}@{stored[-1][1]}" if stored else "")


def _shown(record: TaskRecord) -> bool:
    """A task the screen lists: one with a proposal, an approved task, an LLM call, an attempt or a result (not
    one only a state change has named yet)."""
    return bool(record.proposal or record.approved or record.llm_calls or record.attempts
                or record.finished is not None)


@dataclass
class RunHistory:
    run_id: str = ""
    path: Path | None = None
    backend: str = ""
    models: dict[str, str] = field(default_factory=dict)
    scene: str = ""
    started: float | None = None
    finished: float | None = None
    summary: dict[str, Any] | None = None
    live: bool = False
    fold: EventFold = field(default_factory=EventFold)

    @property
    def tasks(self) -> dict[int, TaskRow]:
        """The rows, built from the fold as it is now (task id -> row, in task order)."""
        return {tid: task_row(r) for tid, r in sorted(self.fold.records.items()) if _shown(r)}

    def approved(self, task_id: int, proposal: dict[str, Any]) -> None:
        """The task as the person approved it (typed with t, or edited): what runs, so what the Runs screen
        names. `proposal_ready` carries only what the curriculum proposed before the person replaced it."""
        self.fold.record(task_id).approved = dict(proposal)

    def add(self, event: dict[str, Any]) -> None:
        kind = event.get("kind")
        if kind == "run_started":
            self.run_id = str(event.get("run_id", self.run_id))
            self.backend = str(event.get("backend", ""))
            self.models = dict(event.get("models") or {})
            self.scene = str(event.get("scene", ""))
            self.started = event.get("t")
        elif kind == "run_finished":
            self.finished = event.get("t")
            self.summary = event.get("summary")
        self.fold.add(event)

    # -- figures for the charts ------------------------------------------------------------------------------

    def ordered_tasks(self) -> list[TaskRow]:
        return list(self.tasks.values())

    def success_series(self) -> list[float]:
        return [1.0 if t.success else 0.0 for t in self.ordered_tasks() if t.success is not None]

    def tokens_series(self) -> list[float]:
        return [float(t.tokens) for t in self.ordered_tasks()]

    @property
    def n_tasks(self) -> int:
        return len(self.tasks)

    @property
    def n_success(self) -> int:
        return sum(1 for t in self.tasks.values() if t.success)

    @property
    def total_tokens(self) -> int:
        return sum(t.tokens for t in self.tasks.values())


def read_events(path: Path) -> list[dict[str, Any]]:
    """The run's events as the report reads them (`loop.recorder.read_jsonl`, the one reader: lines split on
    "\n" only, so an event whose text holds U+2028 is not cut in two and lost), objects only."""
    return [event for event in read_jsonl(path) if isinstance(event, dict)]


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def load_run(run_dir: Path) -> RunHistory:
    history = RunHistory(run_id=run_dir.name, path=run_dir)
    for event in read_events(run_dir / "events.jsonl"):
        history.add(event)
    if history.summary is None and (run_dir / "summary.json").is_file():
        history.summary = _read_json(run_dir / "summary.json")
    # attempt files fill in what the events leave out: the task as approved (`<task>-0/task.json`, a typed or
    # edited task replaces the proposal), and code of attempts written before events carried it
    for task_id, record in history.fold.records.items():
        approved = run_dir / "attempts" / f"{task_id:03d}-0" / "task.json"
        data = _read_json(approved) if approved.is_file() else None
        if isinstance(data, dict):
            record.approved = data
        for n in _attempt_numbers(record):
            code = run_dir / "attempts" / f"{task_id:03d}-{n}" / "code.py"
            if not (record.attempts.get(n) and record.attempts[n].code) and code.is_file():
                try:
                    record.attempts.setdefault(n, AttemptRecord(n)).code = code.read_text(encoding="utf-8")
                except OSError:
                    pass
    return history


def list_runs(runs_dir: Path) -> list[Path]:
    """Run directories (those with an events.jsonl), newest first."""
    try:
        dirs = [p for p in runs_dir.iterdir() if p.is_dir() and (p / "events.jsonl").is_file()]
    except OSError:
        return []
    return sorted(dirs, key=lambda p: p.name, reverse=True)
