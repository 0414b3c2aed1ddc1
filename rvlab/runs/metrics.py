"""The numbers of a report, per run and over a set of runs, computed from run directories alone.

Definitions (the report repeats them under its tables, so a reader never has to guess):
- a task is *attempted* unless it was skipped (no valid proposal, or skipped by a person); rates and means
  over tasks are over attempted tasks, pooled across the runs of a set;
- success rate = completed / attempted; mean per-run success = the mean of each run's success rate (runs
  that attempted nothing are left out); first-attempt success = tasks that succeeded on attempt 1 /
  attempted; mean attempts = attempts / attempted task;
- total tokens = prompt + completion tokens of every task (skipped ones too: they were spent); mean tokens
  per successful task = the tokens of the successful tasks / their number;
- session duration = the run's wall time (`summary.json` when the run finished, a resume carrying the
  earlier segments' time into it; else the span of its events); mean session duration is over runs;
- LLM time (from each call in `llm.jsonl`): LLM seconds = the time rvlab waited for replies, all roles; per
  verified task = LLM seconds / completed tasks; prompt evaluation and generation = the server's own figures, summed
  over the calls that reported both; cached share = cached prompt tokens / all prompt tokens over the calls that
  reported both (the OpenAI-compatible API does, Ollama's does not); Ollama counts only the prompt tokens it
  evaluated, so its token totals leave a reused prefix out;
- critic agreement = verdicts where the programmatic checks and the LLM critic agreed / verdicts where
  both gave one (`agreement` is null when either had no verdict), counting every verdict, retries too;
- only finished tasks count; a task interrupted by a crash is named in the run's notes;
- per task (runs that ran a suite, i.e. named tasks): verified = runs in which the task succeeded / runs
  that ran it; mean attempts and mean tokens are over those runs; why it failed = the failure of the last
  attempt in each run where the task was not verified (failed checks, the error, or the verdict's reason);
- verified by checks = successful tasks whose programmatic checks passed; judged by the critic alone = successful
  tasks that had no checks (critic-only: a small model's word, counted apart and never the same as verified);
- done as meant (suites whose tasks carry a hidden `judge`, rvlab/runs/meant.py): the judge evaluated on the
  task's recorded start and final observations, over judged tasks (skipped ones too: nothing was done);
  verified but not done as meant = verified tasks the judge fails (rvlab's derived checks were wrong: target 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from rvlab.agents.llm.base import backend_label
from rvlab.agents.llm.timing import LLMTime
from rvlab.runs.fold import RunFold, fold_run
from rvlab.runs.meant import judged_tasks, meant_counts, suite_judges
from rvlab.loop.recorder import read_jsonl
from rvlab.runs.reuse import (ReuseMetrics, SkillInfo, reuse_metrics, run_composition, run_skills, solved_by_reuse,
                              sum_compositions, sum_solved_by_reuse)
from rvlab.runs.rundir import SEED_LIBRARY, EvalInfo, RunDir


def _rate(num: float, den: float) -> float | None:
    return round(num / den, 4) if den else None


def _mean(values: list[float], digits: int = 3) -> float | None:
    return round(sum(values) / len(values), digits) if values else None


def _tokens(task: dict[str, Any]) -> int:
    return int(task.get("prompt_tokens") or 0) + int(task.get("completion_tokens") or 0)


def critic_judged(task: dict[str, Any]) -> bool:
    """A task without programmatic checks, judged by the critic alone (summaries before `critic_only` was
    recorded: no check result)."""
    return bool(task.get("critic_only")) or ("critic_only" not in task and task.get("checks_passed") is None)


def verified_by(tasks: list[dict[str, Any]]) -> dict[str, int]:
    """Successes counted apart: by the checks, and by the critic alone (see the definitions above)."""
    done = [t for t in tasks if t.get("success") and not t.get("skipped")]
    critic = sum(critic_judged(t) for t in done)
    return {"checks": len(done) - critic, "critic": critic}


def meant_figures(tasks: list[dict[str, Any]]) -> dict[str, Any]:
    """The done-as-meant counts with their rate (None when no task had a judge)."""
    counts = meant_counts(tasks)
    return counts | {"rate": _rate(counts["done_as_meant"], counts["judged"])}


@dataclass
class RunMetrics:
    run_id: str
    path: str
    backend: str
    model: str
    scene: str
    seed: int | None
    tasks: list[dict[str, Any]]  # finished tasks (TaskStats dicts), in order
    verdicts: int
    comparable: int  # verdicts where both judges gave one
    agreements: int
    duration_s: float
    interrupted: str | None = None  # the task a crash left unfinished
    skills: list[SkillInfo] = field(default_factory=list)
    task_file: str | None = None  # the suite it ran instead of the curriculum
    calls: LLMTime = field(default_factory=LLMTime)  # every LLM call's time, from llm.jsonl
    store: bool | None = None  # loop.store as settings.json records it: False = --no-store (None: not recorded)

    @property
    def llm_time(self) -> dict[str, Any]:
        return self.calls.summary(len(self.completed))

    @property
    def attempted(self) -> list[dict[str, Any]]:
        return [t for t in self.tasks if not t.get("skipped")]

    @property
    def completed(self) -> list[dict[str, Any]]:
        return [t for t in self.attempted if t.get("success")]

    @property
    def success_rate(self) -> float | None:
        return _rate(len(self.completed), len(self.attempted))

    @property
    def first_attempt_rate(self) -> float | None:
        return _rate(sum(bool(t.get("first_attempt_success")) for t in self.attempted), len(self.attempted))

    @property
    def mean_attempts(self) -> float | None:
        return _mean([float(t.get("attempts") or 0) for t in self.attempted])

    @property
    def tokens(self) -> int:
        return sum(_tokens(t) for t in self.tasks)

    @property
    def agreement_rate(self) -> float | None:
        return _rate(self.agreements, self.comparable)

    @property
    def reuse(self) -> ReuseMetrics:
        return reuse_metrics(self.skills)

    def total(self, key: str) -> float:
        return round(sum(float(t.get(key) or 0.0) for t in self.tasks), 3)

    def to_dict(self) -> dict[str, Any]:
        return {
            "run_id": self.run_id, "path": self.path, "backend": self.backend, "model": self.model,
            "scene": self.scene, "seed": self.seed, "tasks_total": len(self.tasks),
            "tasks_attempted": len(self.attempted), "tasks_completed": len(self.completed),
            "success_rate": self.success_rate, "first_attempt_rate": self.first_attempt_rate,
            "mean_attempts": self.mean_attempts, "tokens_total": self.tokens,
            "mean_tokens_per_success": _mean([float(_tokens(t)) for t in self.completed], 2),
            "llm_calls": int(self.total("llm_calls")), "llm_latency_s": self.total("llm_latency_s"),
            "exec_wall_s": self.total("exec_wall_s"), "exec_sim_s": self.total("exec_sim_s"),
            "verdicts": self.verdicts, "verdicts_comparable": self.comparable, "agreements": self.agreements,
            "critic_agreement": self.agreement_rate, "duration_s": self.duration_s, "interrupted": self.interrupted,
            "reuse": self.reuse.to_dict() | {"composition": (composition := run_composition(self.skills)),
                                             "solved_by_reuse": solved_by_reuse(self.tasks, composition)},
            "skills": [s.to_dict() for s in self.skills], "task_file": self.task_file, "store": self.store,
            "verified_by": verified_by(self.tasks), "done_as_meant": meant_figures(self.tasks),
            "llm_time": self.llm_time, "tasks": self.tasks,
        }


def _with_failure(task: dict[str, Any], fold: RunFold) -> dict[str, Any]:
    """The task with a `failure` line: the loop's own when the summary has one, else read from the events."""
    if "failure" in task:
        return task
    if task.get("success"):
        return task | {"failure": ""}
    if task.get("skipped"):
        return task | {"failure": f"skipped ({task.get('ended') or 'no valid proposal'})"}
    record = fold.records.get(task.get("task_id"))  # type: ignore[arg-type]
    return task | {"failure": record.failure() if record is not None else ""}


def run_metrics(run: RunDir | Path | str) -> RunMetrics:
    run = run if isinstance(run, RunDir) else RunDir.load(run)
    fold = fold_run(run)
    verdicts = fold.verdicts
    comparable = [v for v in verdicts if v.get("agreement") is not None]
    interrupted = None
    if fold.pending is not None:
        task = fold.pending.approved or fold.pending.proposal or {}
        interrupted = f"task {fold.pending.task_id + 1} {task.get('name') or '(no proposal yet)'} was interrupted"
    tasks = judged_tasks([_with_failure(t, fold) for t in fold.tasks], fold.records, suite_judges(run.task_file),
                         run.scene)
    return RunMetrics(run_id=run.run_id, path=str(run.path), backend=run.backend, model=run.model, scene=run.scene,
                      seed=run.seed, tasks=tasks, verdicts=len(verdicts),
                      comparable=len(comparable), agreements=sum(1 for v in comparable if v.get("agreement") is True),
                      duration_s=round(run.duration_s, 3), interrupted=interrupted, skills=run_skills(run),
                      task_file=run.task_file, calls=LLMTime().add_records(read_jsonl(run.path / "llm.jsonl")),
                      store=_recorded_store(run))


def _recorded_store(run: RunDir) -> bool | None:
    value = run.setting("loop.store")
    return value if isinstance(value, bool) else None


def default_label(runs: list[RunMetrics]) -> str:
    pairs = sorted({backend_label(r.backend, r.model) for r in runs})
    return pairs[0] if len(pairs) == 1 else "mixed: " + "; ".join(pairs)


def library_label(library: str) -> str:
    """How a report names an evaluation's starting library: `seed skills`, or `library <dir>` (the parent
    too when the directory is just called `library`, as every home's is)."""
    if library == SEED_LIBRARY:
        return "seed skills"
    path = Path(library)
    short = f"{path.parent.name}/{path.name}" if path.name == "library" and path.parent.name else path.name
    return f"library {short or library}"


@dataclass
class TaskRow:
    """One named task over the runs of a set (see the definitions above)."""

    name: str
    runs: int  # runs that ran it
    verified: int  # runs in which it succeeded
    mean_attempts: float | None
    mean_tokens: float | None
    failures: dict[str, int] = field(default_factory=dict)  # why it failed -> in how many runs
    judged: int = 0  # runs in which a hidden judge was evaluated on it
    meant: int = 0  # ... and passed: done as meant
    verified_not_meant: int = 0  # runs in which it was verified but the judge failed it
    critic_judged: int = 0  # runs in which it succeeded on the critic's word alone (no checks)

    @property
    def share(self) -> float | None:
        return _rate(self.verified, self.runs)

    def to_dict(self) -> dict[str, Any]:
        data = {"name": self.name, "runs": self.runs, "verified": self.verified, "verified_share": self.share,
                "mean_attempts": self.mean_attempts, "mean_tokens": self.mean_tokens, "failures": self.failures}
        if self.critic_judged:  # verified on the critic's word alone in some runs: said apart
            data["critic_judged"] = self.critic_judged
        if self.judged:  # the task had a hidden judge (a words suite)
            data |= {"judged": self.judged, "done_as_meant": self.meant,
                     "done_as_meant_share": _rate(self.meant, self.judged), "verified_not_meant": self.verified_not_meant}
        return data


def _task_row(name: str, per_run: list[list[dict[str, Any]]]) -> TaskRow:
    """`per_run`: for each run that ran the task, its instances there (one, unless a name repeats)."""
    verified = [any(t.get("success") for t in ts) for ts in per_run]
    failures: dict[str, int] = {}
    for ok, ts in zip(verified, per_run):
        if not ok:
            reason = str(ts[-1].get("failure") or "(no reason recorded)")
            failures[reason] = failures.get(reason, 0) + 1
    last = [ts[-1] for ts in per_run]  # the instance a repeated name ended with, in each run
    meant = meant_counts(last)
    return TaskRow(name=name, runs=len(per_run), verified=sum(verified),
                   mean_attempts=_mean([float(sum(int(t.get("attempts") or 0) for t in ts)) for ts in per_run]),
                   mean_tokens=_mean([float(sum(_tokens(t) for t in ts)) for ts in per_run], 1), failures=failures,
                   judged=meant["judged"], meant=meant["done_as_meant"], verified_not_meant=meant["verified_not_meant"],
                   critic_judged=sum(bool(t.get("success")) and critic_judged(t) for t in last))


@dataclass
class RunSet:
    """One side of a report: the runs of one configuration (say, one model, or one starting library)."""

    label: str
    runs: list[RunMetrics]
    sources: list[str] = field(default_factory=list)  # the directories named on the command line
    origin: EvalInfo | None = None  # what the evaluation directory says about how the runs started

    @classmethod
    def load(cls, paths: Iterable[Path | str], label: str | None = None, sources: Iterable[Path | str] = (),
             origin: EvalInfo | None = None) -> "RunSet":
        runs = [run_metrics(p) for p in paths]
        return cls(label or default_label(runs), runs, [str(p) for p in sources], origin)

    @property
    def library(self) -> str | None:
        return self.origin.library if self.origin else None

    @property
    def suite(self) -> dict[str, str] | None:
        return self.origin.suite if self.origin else None

    @property
    def store(self) -> bool | None:
        """Whether the runs stored the skills they verified: as the evaluation's plan says, else as every
        run's settings say (None when they differ or do not say). False: each run's library stayed as it
        started (`--no-store`)."""
        if self.origin is not None:
            return self.origin.store
        values = {r.store for r in self.runs}
        return values.pop() if len(values) == 1 else None

    @property
    def named_tasks(self) -> bool:
        """The runs ran a suite: their task names mean the same task in every run, so per-task rows compare."""
        return self.suite is not None or any(r.task_file for r in self.runs)

    @property
    def short_label(self) -> str:
        """The set's name in per-task tables: its starting library when recorded, else its directories' names."""
        if self.library:
            return library_label(self.library) + (", nothing stored" if self.store is False else "")
        return ", ".join(Path(p).name for p in self.sources) or self.label

    def per_task(self) -> list[TaskRow]:
        """A row per task name, in the order the runs met them."""
        by_name: dict[str, list[list[dict[str, Any]]]] = {}
        for run in self.runs:
            mine: dict[str, list[dict[str, Any]]] = {}
            for t in run.tasks:
                mine.setdefault(str(t.get("name") or "?"), []).append(t)
            for name, instances in mine.items():
                by_name.setdefault(name, []).append(instances)
        return [_task_row(name, per_run) for name, per_run in by_name.items()]

    @property
    def tasks(self) -> list[dict[str, Any]]:
        return [t for r in self.runs for t in r.tasks]

    def aggregate(self) -> dict[str, Any]:
        attempted = [t for r in self.runs for t in r.attempted]
        completed = [t for t in attempted if t.get("success")]
        per_run = [len(r.completed) / len(r.attempted) for r in self.runs if r.attempted]
        comparable = sum(r.comparable for r in self.runs)
        reuse = reuse_metrics(s for r in self.runs for s in r.skills)
        compositions = [run_composition(r.skills) for r in self.runs]  # each run's once: two figures read it
        llm_time = self.llm_time()
        return {
            "runs": len(self.runs),
            "tasks_attempted": len(attempted),
            "tasks_completed": len(completed),
            "success_rate": _rate(len(completed), len(attempted)),
            "mean_run_success": _mean(per_run, 4),
            "mean_attempts": _mean([float(t.get("attempts") or 0) for t in attempted]),
            "first_attempt_rate": _rate(sum(bool(t.get("first_attempt_success")) for t in attempted), len(attempted)),
            "tokens_total": sum(_tokens(t) for t in self.tasks),
            "mean_tokens_per_success": _mean([float(_tokens(t)) for t in completed], 2),
            "mean_duration_s": _mean([r.duration_s for r in self.runs]),
            "llm_calls": sum(int(t.get("llm_calls") or 0) for t in self.tasks),
            "llm_latency_s": round(sum(float(t.get("llm_latency_s") or 0) for t in self.tasks), 3),
            "exec_wall_s": round(sum(float(t.get("exec_wall_s") or 0) for t in self.tasks), 3),
            "verdicts": sum(r.verdicts for r in self.runs),
            "verdicts_comparable": comparable,
            "agreements": sum(r.agreements for r in self.runs),
            "critic_agreement": _rate(sum(r.agreements for r in self.runs), comparable),
            "verified_by": verified_by(self.tasks),
            "done_as_meant": meant_figures(self.tasks),
            "reuse": reuse.to_dict() | {
                "composition": sum_compositions(compositions),
                "solved_by_reuse": sum_solved_by_reuse(solved_by_reuse(r.tasks, c)
                                                       for r, c in zip(self.runs, compositions))},
            "llm_s_per_verified_task": llm_time["llm_s_per_verified_task"],
            "prompt_eval_s": llm_time["total"]["prompt_eval_s"], "generation_s": llm_time["total"]["generation_s"],
            "cached_share": llm_time["total"]["cached_share"],
            "llm_time": llm_time,
        }

    def llm_time(self) -> dict[str, Any]:
        """The LLM time of every run of the set together, per verified task of the set."""
        calls = LLMTime()
        for r in self.runs:
            calls.merge(r.calls)
        return calls.summary(sum(len(r.completed) for r in self.runs))

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"label": self.label, "sources": self.sources, "library": self.library,
                                "suite": self.suite, "store": self.store, "aggregate": self.aggregate()}
        if self.named_tasks:
            rows = self.per_task()
            data["per_task"] = [row.to_dict() for row in rows]
            data["per_task_verified"] = {"verified": sum(r.verified for r in rows), "total": sum(r.runs for r in rows)}
            if any(r.judged for r in rows):  # a suite with hidden judges: done as meant beside verified
                data["per_task_verified"] |= {"judged": sum(r.judged for r in rows),
                                              "done_as_meant": sum(r.meant for r in rows),
                                              "verified_not_meant": sum(r.verified_not_meant for r in rows)}
        return data | {"runs": [r.to_dict() for r in self.runs]}


def task_labels(sets: list[RunSet]) -> list[str]:
    """The sets' names in per-task tables and plots; when two would read alike, the aggregate's labels."""
    labels = [s.short_label for s in sets]
    return labels if len(set(labels)) == len(labels) else [s.label for s in sets]
