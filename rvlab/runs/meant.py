""""Done as meant": a words suite's hidden judge evaluated on a task's real final world, after the run.

Why after the run, from the run directory, and here: rvlab's own "verified" says its derived checks passed, which
is worth nothing when the checks were wrong (the worst outcome: a wrong goal verified, and nothing says so). The
judge is what the person meant (`judge = [...]` in a task file, `TaskFile.judges`); it is read only by the
report side, from the task file the run names, so no prompt, planner, critic, decomposition or event of the run
can have seen it (the run is handed TaskSpecs, which have no judge field).

Which world: the judge is evaluated on the real observations the run recorded, `pre` of the task's first
attempt that ran (the task's start, which `unchanged` compares with) and `post` of its last attempt that ran
(the world the task left). A task no attempt of which ran is not done as meant (nothing moved).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from rvlab.agents import checks as ck
from rvlab.runs.fold import TaskRecord


@dataclass
class Meant:
    """One task's "done as meant": `done` is None when it cannot be said (the judge does not fit the scene)."""

    done: bool | None
    failed: list[str] = field(default_factory=list)  # the judge's failed checks (their measured details)
    problem: str = ""  # why it cannot be said, or "nothing ran"

    def to_dict(self) -> dict[str, Any]:
        return {"done_as_meant": self.done, "judge_failed": list(self.failed), "judge_problem": self.problem}


def suite_judges(task_file: str | Path | None) -> dict[str, list[dict[str, Any]]]:
    """The judges of the task file a run ran ({} when it ran none, it is gone, or it has no judges): a report
    of an old run, or of a suite without judges, shows no "done as meant" rather than failing."""
    if not task_file:
        return {}
    from rvlab.tasks.taskfile import TaskFileError, load_task_file

    try:
        return load_task_file(task_file).judges
    except TaskFileError:
        return {}


def _ran(record: TaskRecord) -> list[dict[str, Any]]:
    """The results of the attempts that ran, in attempt order, each with both observations."""
    out = []
    for n in sorted(record.attempts):
        result = record.attempts[n].result or {}
        if isinstance(result.get("pre"), Mapping) and isinstance(result.get("post"), Mapping):
            out.append(result)
    return out


def judge_task(judge: list[dict[str, Any]], record: TaskRecord | None) -> Meant:
    """The judge on the task's start and final observations (see the module docstring)."""
    ran = _ran(record) if record is not None else []
    if not ran:
        return Meant(False, problem="nothing ran")
    pre, post = ran[0]["pre"], ran[-1]["post"]
    checks, problems = ck.validate_checks(judge, list((pre.get("objects") or {})))
    if problems:
        return Meant(None, problem="judge: " + "; ".join(problems))
    results = ck.evaluate_all(checks, pre, post)
    return Meant(bool(ck.all_passed(results)), failed=[r.detail for r in results if not r.passed])


def judged_tasks(tasks: list[dict[str, Any]], records: Mapping[int, TaskRecord],
                 judges: Mapping[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """The run's task dicts, each task with a judge given its `Meant` fields; the others unchanged."""
    out = []
    for task in tasks:
        judge = judges.get(str(task.get("name")))
        if judge is None:
            out.append(task)
            continue
        out.append(task | judge_task(judge, records.get(task.get("task_id"))).to_dict())  # type: ignore[arg-type]
    return out


def meant_counts(tasks: list[dict[str, Any]]) -> dict[str, int]:
    """Over judged tasks: how many were judged, done as meant, verified, and verified but not done as meant
    (rvlab's derived checks were wrong: the figure to keep at 0)."""
    judged = [t for t in tasks if "done_as_meant" in t]
    return {"judged": len(judged),
            "done_as_meant": sum(t["done_as_meant"] is True for t in judged),
            "verified": sum(bool(t.get("success")) for t in judged),
            "verified_not_meant": sum(bool(t.get("success")) and t["done_as_meant"] is False for t in judged)}
