""""Done as meant": a words suite's hidden judge evaluated on a task's real final world, after the run.

Why after the run, from the run directory, and here: rvlab's own "verified" says its derived checks passed, which
is worth nothing when the checks were wrong (the worst outcome: a wrong goal verified, and nothing says so). The
judge is what the person meant (`judge = [...]` in a task file, `TaskFile.judges`); it is read only by the
report side, from the task file the run names, so no prompt, planner, critic, decomposition or event of the run
can have seen it (the run is handed TaskSpecs, which have no judge field).

Which world: the judge is evaluated on the real observations the run recorded, `pre` of the task's first
attempt that ran (the task's start, which `unchanged` compares with) and `post` of its last attempt that ran
(the world the task left). A task no attempt of which ran is not done as meant (nothing moved).

Which layout: a judge names spots and objects picked out on the layout its task file names (the task's seed,
else the scene's fixed layout), so it says nothing about a task that started elsewhere (a run given a seed of
its own): such a task is "cannot say", named, never a verdict on the wrong layout. `rvlab eval` gives the
runs of a judged suite no seed for this reason (rvlab.runs.evaluate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from rvlab.goals import vocabulary as ck
from rvlab.runs.fold import TaskRecord

LAYOUT_TOL = 0.01
"""How far (m) an object's recorded start may lie from where the judge's layout puts it: settling moves a resting
object by a millimetre or two; another layout moves them by centimetres."""


@dataclass(frozen=True)
class Judge:
    """A task's hidden judge and the layout it was written for."""

    checks: list[dict[str, Any]]
    scene: str | None = None  # the task's scene as its file says (None: the run's own)
    seed: int | None = None  # the layout's seed (None: the scene's fixed layout)


@dataclass
class Meant:
    """One task's "done as meant": `done` is None when it cannot be said (the judge does not fit the scene)."""

    done: bool | None
    failed: list[str] = field(default_factory=list)  # the judge's failed checks (their measured details)
    problem: str = ""  # why it cannot be said, or "nothing ran"

    def to_dict(self) -> dict[str, Any]:
        return {"done_as_meant": self.done, "judge_failed": list(self.failed), "judge_problem": self.problem}


def suite_judges(task_file: str | Path | None) -> dict[str, Judge]:
    """The judges of the task file a run ran ({} when it ran none, it is gone, or it has no judges): a report
    of an old run, or of a suite without judges, shows no "done as meant" rather than failing."""
    if not task_file:
        return {}
    from rvlab.tasks.taskfile import TaskFileError, load_task_file

    try:
        parsed = load_task_file(task_file)
    except TaskFileError:
        return {}
    return {t.name: Judge(parsed.judges[t.name], t.scene, t.seed) for t in parsed.tasks if t.name in parsed.judges}


def _ran(record: TaskRecord) -> list[dict[str, Any]]:
    """The results of the attempts that ran, in attempt order, each with both observations."""
    out = []
    for n in sorted(record.attempts):
        result = record.attempts[n].result or {}
        if isinstance(result.get("pre"), Mapping) and isinstance(result.get("post"), Mapping):
            out.append(result)
    return out


def other_layout(judge: Judge, pre: Mapping[str, Any], run_scene: str) -> str:
    """Why the recorded start is not the layout the judge was written for ("" when it is)."""
    from rvlab.goals.observe import seeded_observation
    from rvlab.sim.scene import SceneError

    layout = f"seed {judge.seed}" if judge.seed is not None else "the scene's fixed layout"
    try:
        expected = seeded_observation(judge.scene or run_scene, judge.seed)["objects"]
    except SceneError as exc:
        return f"its layout cannot be built: {exc}"
    started = pre.get("objects") or {}
    for name, obj in expected.items():
        at = (started.get(name) or {}).get("position")
        if not at or math.dist(at[:2], obj["position"][:2]) > LAYOUT_TOL:
            return f"the task started on another layout than its judge was written for ({layout}; {name} differs)"
    return ""


def judge_task(judge: Judge, record: TaskRecord | None, run_scene: str = "tabletop") -> Meant:
    """The judge on the task's start and final observations (see the module docstring); `run_scene`: where a
    task without a scene of its own ran."""
    ran = _ran(record) if record is not None else []
    if not ran:
        return Meant(False, problem="nothing ran")
    pre, post = ran[0]["pre"], ran[-1]["post"]
    elsewhere = other_layout(judge, pre, run_scene)
    if elsewhere:
        return Meant(None, problem=elsewhere)
    checks, problems = ck.validate_checks(judge.checks, list((pre.get("objects") or {})))
    if problems:
        return Meant(None, problem="judge: " + "; ".join(problems))
    results = ck.evaluate_all(checks, pre, post)
    return Meant(bool(ck.all_passed(results)), failed=[r.detail for r in results if not r.passed])


def judged_tasks(tasks: list[dict[str, Any]], records: Mapping[int, TaskRecord], judges: Mapping[str, Judge],
                 run_scene: str = "tabletop") -> list[dict[str, Any]]:
    """The run's task dicts, each task with a judge given its `Meant` fields; the others unchanged."""
    out = []
    for task in tasks:
        judge = judges.get(str(task.get("name")))
        if judge is None:
            out.append(task)
            continue
        record = records.get(task.get("task_id"))  # type: ignore[arg-type]
        out.append(task | judge_task(judge, record, run_scene).to_dict())
    return out


def meant_counts(tasks: list[dict[str, Any]]) -> dict[str, int]:
    """Over judged tasks: how many were judged, done as meant, verified, and verified but not done as meant
    (rvlab's derived checks were wrong: the figure to keep at 0); a task the judge cannot say about (another
    layout, a judge that fits no scene) is not judged."""
    judged = [t for t in tasks if t.get("done_as_meant") is not None]
    return {"judged": len(judged), "cannot_say": sum("done_as_meant" in t and t["done_as_meant"] is None for t in tasks),
            "done_as_meant": sum(t["done_as_meant"] is True for t in judged),
            "verified": sum(bool(t.get("success")) for t in judged),
            "verified_not_meant": sum(bool(t.get("success")) and t["done_as_meant"] is False for t in judged)}
