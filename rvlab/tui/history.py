"""Runs as the lab's Runs screen shows them: a fold over a run's events (live, or from `events.jsonl`).

Plain Python (no textual): `RunHistory.add(event_dict)` for every event, `load_run(dir)` for a past run,
`list_runs(runs_dir)` for the run directories, newest first.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rvlab.loop.recorder import read_jsonl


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

    def attempt(self, n: int) -> AttemptRow:
        if n not in self.attempts:
            self.attempts[n] = AttemptRow(self.task_id, n)
        return self.attempts[n]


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
    tasks: dict[int, TaskRow] = field(default_factory=dict)
    live: bool = False

    def task(self, task_id: int) -> TaskRow:
        if task_id not in self.tasks:
            self.tasks[task_id] = TaskRow(task_id)
        return self.tasks[task_id]

    def approved(self, task_id: int, proposal: dict[str, Any]) -> None:
        """The task as the person approved it (typed with t, or edited): what runs, so what the Runs screen
        names. `proposal_ready` carries only what the curriculum proposed before the person replaced it."""
        task = self.task(task_id)
        task.proposal = dict(proposal)
        task.name = str(proposal.get("name", "") or task.name)
        task.description = str(proposal.get("description", "") or task.description)
        task.difficulty = proposal.get("difficulty", task.difficulty)

    def add(self, event: dict[str, Any]) -> None:
        kind = event.get("kind")
        task_id = int(event.get("task_id", 0) or 0)
        attempt = int(event.get("attempt", 0) or 0)
        if kind == "run_started":
            self.run_id = str(event.get("run_id", self.run_id))
            self.backend = str(event.get("backend", ""))
            self.models = dict(event.get("models") or {})
            self.scene = str(event.get("scene", ""))
            self.started = event.get("t")
        elif kind == "run_finished":
            self.finished = event.get("t")
            self.summary = event.get("summary")
        elif kind == "proposal_ready":
            task = self.task(task_id)
            proposal = event.get("proposal") or {}
            task.proposal = proposal
            task.name = str(proposal.get("name", ""))
            task.description = str(proposal.get("description", ""))
            task.difficulty = proposal.get("difficulty")
        elif kind == "llm_called":
            task = self.task(task_id)
            pt, ct, lat = int(event.get("prompt_tokens", 0)), int(event.get("completion_tokens", 0)), float(
                event.get("latency_s", 0.0))
            task.prompt_tokens += pt
            task.completion_tokens += ct
            task.llm_latency_s += lat
            if attempt > 0:
                row = task.attempt(attempt)
                row.prompt_tokens += pt
                row.completion_tokens += ct
                row.llm_latency_s += lat
                row.llm_calls += 1
        elif kind == "code_ready":
            row = self.task(task_id).attempt(max(1, attempt))
            row.code = str(event.get("code", ""))
            row.problems = list(event.get("problems") or [])
        elif kind == "log_line":
            self.task(task_id).attempt(max(1, attempt)).logs.append(str(event.get("text", "")))
        elif kind == "execution_finished":
            row = self.task(task_id).attempt(max(1, attempt))
            result = event.get("result") or {}
            row.exec_wall_s = result.get("wall_time_s")
            row.sim_time_s = result.get("sim_time_s")
            row.ended = str(result.get("ended", ""))
            row.error = result.get("error")
            if result.get("logs") and not row.logs:
                row.logs = [str(x) for x in result["logs"]]
        elif kind == "verdict_ready":
            self.task(task_id).attempt(max(1, attempt)).verdict = event.get("verdict")
        elif kind == "reflection_ready":
            self.task(task_id).attempt(max(1, attempt)).reflection = event.get("reflection")
        elif kind == "skill_stored":
            self.task(task_id).stored = f"{event.get('name')}@{event.get('version')}"
        elif kind == "task_finished":
            task = self.task(task_id)
            task.summary = event.get("summary") or {}
            if task.summary.get("name") and not task.summary.get("skipped"):
                task.name = str(task.summary["name"])  # the loop's name for the task that ran

    # -- figures for the charts ------------------------------------------------------------------------------

    def ordered_tasks(self) -> list[TaskRow]:
        return [self.tasks[k] for k in sorted(self.tasks)]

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


def load_run(run_dir: Path) -> RunHistory:
    history = RunHistory(run_id=run_dir.name, path=run_dir)
    for event in read_events(run_dir / "events.jsonl"):
        history.add(event)
    if history.summary is None and (run_dir / "summary.json").is_file():
        try:
            history.summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            pass
    # attempt files fill in what the events leave out: the task as approved (`<task>-0/task.json`, a typed or
    # edited task replaces the proposal), and code of attempts written before events carried it
    for task in history.tasks.values():
        approved = run_dir / "attempts" / f"{task.task_id:03d}-0" / "task.json"
        if approved.is_file():
            try:
                data = json.loads(approved.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                data = None
            if isinstance(data, dict):
                history.approved(task.task_id, data)
        for row in task.attempts.values():
            adir = run_dir / "attempts" / f"{task.task_id:03d}-{row.attempt}"
            if not row.code and (adir / "code.py").is_file():
                try:
                    row.code = (adir / "code.py").read_text(encoding="utf-8")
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
