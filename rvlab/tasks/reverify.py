"""Re-verify a stored skill on the task it was learned for, not on whether run() says True.

`skills verify` used to run a skill with its defaults on some layout and trust its return value; on a new
layout a learned skill then "failed" for a stale reason (its default target is occupied there) and the only
reason given was "run returned False". A learned skill keeps its task (the proposal with its checks, in its
provenance as `learned_task`), so that task is re-run and judged by its checks, like the loop judges it:
- on its own layout (the scene and seed it was learned on);
- with `seeds`, on seeded layouts of that scene, re-targeted. A target at its own object's learned start
  (a cube turned where it stands) follows that object to its start on the new layout; every other absolute
  target, and every default of the skill equal to one, keeps its offset from the start of the first object
  the task moves (the same move from its new start; relative checks such as on_top, stack or in_box follow
  the objects by themselves). Where that target is not valid, the spot itself is kept while it is free. A
  layout where neither is valid is reported as `not re-targetable` with the geometry problem, never as
  failed. The skill is then called as the loop would call it there, when the loop would call it
  alone: with the arguments of direct reuse's one covering call of the re-targeted task
  (`rvlab.agents.covering`), so a stored chain's spot inside a fixture that stands elsewhere now is the
  solver's spot on this layout, not the default of the layout it was learned on.
A failure names its failed checks and the end of the skill's log. Skills with no learned task (seed skills,
hand-added ones) are run with their defaults and judged by run() alone, and the result says so.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

from rvlab.agents.covering import covering_calls
from rvlab.agents.curriculum import geometry_problems
from rvlab.agents.decompose import decompose
from rvlab.goals import vocabulary as ck
from rvlab.goals.geometry import shifted_xy
from rvlab.goals.predicates import named_point, point_moved

PASSED, FAILED, NOT_RETARGETABLE = "passed", "failed", "not re-targetable"
LOG_TAIL = 3
SAME = 0.005
"""A skill default this close to a task target (in x and y) is that target: models round the checks' numbers.
A default farther off but within the target check's own tolerance is that target too: the skill passed the
check with it (seen: a 1.5B skill kept the example's [0.5, 0.1] for a task at [0.5, 0.11], tolerance 0.01, and
every seeded layout then ran it at the stale spot)."""


@dataclass
class LayoutResult:
    """One run of a skill's task on one layout."""

    layout: str  # "learned" or "seed N"
    status: str  # passed | failed | not re-targetable
    reason: str = ""
    failed_checks: list[str] = field(default_factory=list)
    retargeted: bool = False
    kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass
class SkillReverification:
    """Every layout a skill version was re-run on; `judged_by` says whether its task's checks decided."""

    ref: str
    scene: str
    judged_by: str  # "checks" (the learned task) or "run()" (no learned task kept)
    layouts: list[LayoutResult] = field(default_factory=list)
    skipped: str = ""  # why nothing was run (arguments without defaults)

    @property
    def status(self) -> str:
        if self.skipped:
            return "skipped"
        states = {r.status for r in self.layouts}
        if FAILED in states:
            return FAILED
        return PASSED if PASSED in states else NOT_RETARGETABLE

    def summary(self) -> str:
        if self.skipped:
            return f"skipped ({self.skipped})"
        count = {s: sum(1 for r in self.layouts if r.status == s) for s in (PASSED, FAILED, NOT_RETARGETABLE)}
        parts = [f"{count[PASSED]} of {len(self.layouts)} layouts passed"]
        if count[NOT_RETARGETABLE]:
            parts.append(f"{count[NOT_RETARGETABLE]} not re-targetable")
        first = next((r for r in self.layouts if r.status == FAILED), None)
        text = f"{self.status.upper() if self.status == FAILED else self.status}: " + ", ".join(parts)
        if first is not None:
            text += f"; first failure on {first.layout}: {first.reason}"
        return text + ("" if self.judged_by == "checks" else " (no learned task kept: judged by run() alone)")

    def to_dict(self) -> dict[str, Any]:
        return {"ref": self.ref, "scene": self.scene, "judged_by": self.judged_by, "status": self.status,
                "skipped": self.skipped or None, "layouts": [asdict(r) for r in self.layouts]}


def learned_task(record: Any) -> Mapping[str, Any] | None:
    """The task a version was learned for, when its provenance kept one with checks."""
    task = (getattr(getattr(record, "provenance", None), "extra", None) or {}).get("learned_task")
    return task if isinstance(task, Mapping) and task.get("checks") else None


# ------------------------------------------------------------------------------------------- re-targeting

def _absolute_targets(checks: Sequence[Mapping[str, Any]]) -> list[tuple[float, float, float]]:
    """(x, y, how near a default must be to count as this target) of every absolute target."""
    out = []
    for c in checks:
        spot = named_point(c)  # the point the check writes out (its predicate's one reading of it)
        if spot is not None:
            tol = c.get("tol")
            near = max(SAME, float(tol)) if isinstance(tol, (int, float)) and not isinstance(tol, bool) else SAME
            out.append((float(spot[0]), float(spot[1]), near))
    return out


def _is_point(value: Any) -> bool:
    return (isinstance(value, (list, tuple)) and len(value) in (2, 3)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value))


def _shift(value: Any, targets: Sequence[tuple[float, float, float]], dx: float, dy: float) -> Any:
    """`value` with every [x, y] / [x, y, z] that is one of the task's targets moved by (dx, dy)."""
    if _is_point(value):
        if any(abs(value[0] - tx) < SAME and abs(value[1] - ty) < SAME
               or math.hypot(value[0] - tx, value[1] - ty) <= near + 1e-9 for tx, ty, near in targets):
            moved = shifted_xy(value, dx, dy)
            return type(value)(moved) if isinstance(value, tuple) else moved
        return value
    if isinstance(value, (list, tuple)):
        return type(value)(_shift(v, targets, dx, dy) for v in value)
    return value


def _kept_at_own_start(checks: Sequence[Mapping[str, Any]], before: Mapping[str, Any],
                       after: Mapping[str, Any]) -> str | None:
    """The object a check's point kept where it stood at the learned start (a cube turned in place: its
    `near_xy` is its own start), when one did; its targets mean "where it stands", so they follow it."""
    for c in checks:
        obj, spot = c.get("obj"), named_point(c)
        if spot is not None and isinstance(obj, str) and obj in before and obj in after:
            start = before[obj]["position"]
            if math.hypot(float(spot[0]) - float(start[0]), float(spot[1]) - float(start[1])) < SAME:
                return obj
    return None


def retarget(checks: Sequence[Mapping[str, Any]], kwargs: Mapping[str, Any], learned: Mapping[str, Any],
             now: Mapping[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any], bool] | str:
    """The task's checks and the skill's arguments for the layout `now`, or why it cannot be re-targeted.

    Every absolute target keeps its offset from the start of the object the task moves (the object kept at its
    own start, else the first moved one): the same move from where that object stands now. Why not the spot
    itself: from another start it is another task (a block pushed 7 cm on the learned layout was asked to go
    33 cm across the table, through the other objects, and the push stopped on them). When the moved target
    is not valid there (`geometry_problems`), the spot itself is kept while it is free."""
    checks = [dict(c) for c in checks]
    before, after = learned.get("objects") or {}, now.get("objects") or {}
    own = _kept_at_own_start(checks, before, after)
    targets = _absolute_targets(checks)
    anchor = own or next((m for m in ck.moved_objects(checks) if m in before and m in after), None)
    moved_problem = ""
    if targets and anchor is not None:
        dx = after[anchor]["position"][0] - before[anchor]["position"][0]
        dy = after[anchor]["position"][1] - before[anchor]["position"][1]
        if abs(dx) > 1e-9 or abs(dy) > 1e-9:
            shifted = [point_moved(copy.deepcopy(c), dx, dy) for c in checks]
            again = geometry_problems(shifted, now)
            if not again:
                return shifted, {k: _shift(v, targets, dx, dy) for k, v in kwargs.items()}, True
            moved_problem = f"moved with {anchor}: {again[0]}"
    problems = geometry_problems(checks, now)
    if not problems:
        return checks, dict(kwargs), False
    return f"{problems[0]}; {moved_problem}" if moved_problem else problems[0]


def loop_arguments(record: Any, checks: Sequence[Mapping[str, Any]], observation: Mapping[str, Any]
                   ) -> dict[str, Any] | None:
    """The arguments the loop would call `record` with for `checks` in `observation` (direct reuse's one
    covering call of the task's decomposition, when it is this skill's), or None when the loop would not call
    it alone. Why: a stored chain's defaults are the spots of the layout it was learned on (a cube's place
    inside a drawer that stands elsewhere now), which no shift of the checks' targets reaches; the solver
    places them again, as it does when the skill is reused."""
    calls = covering_calls(decompose(checks, observation, [record]))
    if calls is None or len(calls) != 1 or calls[0].skill != record.name:
        return None
    return dict(calls[0].kwargs)


# ------------------------------------------------------------------------------------------- judging

def judge(result: Any, checks: Sequence[Mapping[str, Any]] | None) -> tuple[bool, str, list[str]]:
    """Passed, the reason when not, and the failed checks: the checks decide; run() must also return True."""
    logs = [str(line) for line in (getattr(result, "logs", None) or [])][-LOG_TAIL:]
    tail = f" (log: {' | '.join(logs)})" if logs else ""
    error = getattr(result, "error", None)
    if error is not None:
        summary = getattr(error, "summary", None)
        return False, (summary() if callable(summary) else str(error)) + tail, []
    if checks is None:
        ok = bool(getattr(result, "ok", False))
        return ok, "" if ok else f"run returned {getattr(result, 'returned', None)!r}{tail}", []
    results = ck.evaluate_all(checks, result.pre or {}, result.post or {})
    failed = [r.detail for r in results if not r.passed]
    if failed:
        return False, f"{len(failed)} of {len(results)} checks failed (first: {failed[0]}){tail}", failed
    if not getattr(result, "ok", False):
        return False, f"every check passed but run() returned {getattr(result, 'returned', None)!r}{tail}", []
    return True, "", []


class TaskReverifier:
    """One world and one sandbox worker per scene, reused for every version and layout of that scene."""

    def __init__(self, library: Any, settings: Any) -> None:
        self.library, self.settings = library, settings
        self._worlds: dict[str, tuple[Any, Any]] = {}

    def _world(self, scene: str) -> tuple[Any, Any]:
        if scene not in self._worlds:
            from rvlab.sandbox.runner import SandboxRunner
            from rvlab.sim.scene import load_scene
            from rvlab.sim.world import World

            world = World(load_scene(scene), speed=self.settings.sim.speed)
            self._worlds[scene] = (world, SandboxRunner(world, self.settings.sandbox, self.library))
        return self._worlds[scene]

    def verify(self, record: Any, seeds: Iterable[int] = (), seed: int | None = None) -> SkillReverification:
        """`seeds`: the seeded layouts a learned task is re-targeted to; `seed`: the layout a skill without a
        learned task runs on (the scene's fixed layout for None)."""
        task = learned_task(record)
        prov = getattr(record, "provenance", None)
        scene = str(getattr(prov, "scene", None) or self.settings.sim.scene)
        out = SkillReverification(record.ref, scene, "checks" if task else "run()")
        required = [k.name for k in record.kwargs if k.required]
        if required:
            out.skipped = f"needs arguments without defaults: {', '.join(required)}"
            return out
        world, runner = self._world(scene)
        source = self.library.read_source(record.name, record.version)
        checks = [dict(c) for c in task["checks"]] if task else None
        kwargs = record.kwarg_defaults()
        start = task.get("start") if task else None  # the learned task's declared start (rvlab.sim.start_state)
        world.relayout(getattr(prov, "seed", None) if task else seed)
        learned = world.observation()
        first = "learned" if task else f"seed {seed}"
        out.layouts.append(self._from_start(world, start, first) or
                           self._run(runner, world, source, record.name, first, checks, kwargs, False))
        for other in seeds if task else ():
            world.relayout(other)
            planned = retarget(checks, kwargs, learned, world.observation())
            unset = self._from_start(world, start, f"seed {other}")
            if unset is not None:
                out.layouts.append(unset)
                continue
            if isinstance(planned, str):
                out.layouts.append(LayoutResult(f"seed {other}", NOT_RETARGETABLE, planned))
                continue
            moved_checks, moved_kwargs, retargeted = planned
            called = loop_arguments(record, moved_checks, world.observation())
            if called is not None and any(moved_kwargs.get(k) != v for k, v in called.items()):
                moved_kwargs, retargeted = {**moved_kwargs, **called}, True
            out.layouts.append(self._run(runner, world, source, record.name, f"seed {other}", moved_checks,
                                         moved_kwargs, retargeted))
        return out

    @staticmethod
    def _from_start(world: Any, start: Any, layout: str) -> LayoutResult | None:
        """Bring the learned task's start about on this layout, as the loop did before its attempts (a close
        skill re-run on a closed drawer would pass without doing anything); a failed layout when the arm could
        not, None when it did or there is none."""
        if not start:
            return None
        from rvlab.sim.start_state import StartFailed, bring_about

        try:
            bring_about(world, start)
        except StartFailed as exc:
            return LayoutResult(layout, FAILED, f"its start could not be set up: {exc}", [], False, {})
        return None

    @staticmethod
    def _run(runner: Any, world: Any, source: str, name: str, layout: str, checks: list[dict[str, Any]] | None,
             kwargs: dict[str, Any], retargeted: bool) -> LayoutResult:
        world.reset()
        ok, reason, failed = judge(runner.run(source, dict(kwargs), name), checks)
        return LayoutResult(layout, PASSED if ok else FAILED, reason, failed, retargeted, dict(kwargs))

    def close(self) -> None:
        for world, runner in self._worlds.values():
            for thing in (runner, world):
                try:
                    thing.close()
                except Exception:  # noqa: BLE001 - shutting down; nothing useful to report
                    pass
        self._worlds.clear()


def reverify(library: Any, records: Iterable[Any], settings: Any, seeds: Iterable[int] = (), seed: int | None = None,
             on_result: Callable[[SkillReverification], None] | None = None) -> list[SkillReverification]:
    """Re-run each version's task on its layout (and `seeds`; a skill without a task on `seed`), and record
    the outcome in its sidecar."""
    from rvlab.library.records import Verification

    seeds = list(seeds)
    out: list[SkillReverification] = []
    verifier = TaskReverifier(library, settings)
    try:
        for record in records:
            started = time.time()
            result = verifier.verify(record, seeds, seed)
            if not result.skipped:
                first = next((r for r in result.layouts if r.status == FAILED), None)
                library.record_verification(record.name, record.version, Verification(
                    time=started, ok=result.status != FAILED, scene=result.scene,
                    seed=seed if result.judged_by == "run()" else None,
                    ended=None, error=None if first is None else f"{first.layout}: {first.reason}",
                    extra={"judged_by": result.judged_by, "layouts": [asdict(r) for r in result.layouts]}))
            out.append(result)
            if on_result is not None:
                on_result(result)
    finally:
        verifier.close()
    return out
