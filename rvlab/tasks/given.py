"""A given task (from a task file, a suite or `rvlab solve`) -> a validated TaskProposal for the scene it runs in.

The checks decide a verdict, so where they come from is recorded with the task (`checks_origin`):
- `given`: written in the task file, validated against the scene like any proposal (a bad target is refused
  before anything runs, with the problem named);
- `phrase_rules`: the description is one of the phrasings `checks_from_request` knows (no LLM call);
- `llm`: the words model turned the description into checks (rvlab.agents.words: piece by piece, the pieces the
  phrase rules read taken from them, the guards built by rvlab; validated against the scene, each piece re-asked
  with its problems like any proposal);
- `none`: nothing produced checks, so the LLM critic alone judges the task (`critic_only`, said in every output).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

from rvlab.agents import curriculum as cur
from rvlab.agents.prompts import LLMCall
from rvlab.agents.proposal import TaskProposal
from rvlab.agents.words import derive_words
from rvlab.goals import agreement
from rvlab.goals import vocabulary as ck
from rvlab.goals import selectors
from rvlab.goals.check import to_dicts
from rvlab.goals.phrases.requests import checks_from_request
from rvlab.goals.readback import readback
from rvlab.tasks.taskfile import TaskFile, TaskFileError, TaskSpec, load_task_file

Obs = Mapping[str, Any]
ORIGINS = ("given", "phrase_rules", "llm", "none")
ORIGIN_WORDS = {"given": "as given", "phrase_rules": "from the phrase rules", "llm": "derived by the LLM", "none": ""}
"""How outputs say where checks came from (`checks from the phrase rules: ...`), the README's words."""


@dataclass
class GivenTask:
    """The outcome of preparing one given task: a proposal to run, or the problems that stop it."""

    spec: TaskSpec
    proposal: TaskProposal | None
    checks_origin: str
    problems: list[str] = field(default_factory=list)
    calls: list[LLMCall] = field(default_factory=list)
    selected: list[str] = field(default_factory=list)  # each selector resolved: "checks[0].obj: ... = name"

    @property
    def critic_only(self) -> bool:
        return self.proposal is not None and not self.proposal.checks

    @property
    def readback(self) -> str:
        """The goal said back in one sentence (rvlab.goals.readback), for a person to read before it runs."""
        return readback(self.proposal.checks) if self.proposal is not None and self.proposal.checks else ""


def _difficulty(spec: TaskSpec, checks: list[dict[str, Any]]) -> int:
    if spec.difficulty is not None:
        return spec.difficulty
    return min(10, 1 + len(ck.moved_objects(checks))) if checks else 3


def _proposal(spec: TaskSpec, checks: list[dict[str, Any]], source: str) -> TaskProposal:
    return TaskProposal(name=spec.name, description=spec.description,
                            success_criteria=spec.success_criteria or spec.description, checks=checks,
                            difficulty=_difficulty(spec, checks), required_skills=list(spec.required_skills),
                            source=source)


def prepare(spec: TaskSpec, observation: Obs, *, llm: Any = None, settings: Any = None, library: Iterable[Any] = (),
            source: str = "user", on_token: Any = None, rules: bool = True) -> GivenTask:
    """Checks given, else from the phrase rules, else from the LLM (when one is given), else none. `rules=False`
    skips the phrase rules (`rvlab bench words --no-rules` measures the model alone)."""
    given = _prepare(spec, observation, llm=llm, settings=settings, library=library, source=source, on_token=on_token,
                     rules=rules)
    if given.proposal is not None:
        given.proposal.checks_origin = given.checks_origin
    return given


def _prepare(spec: TaskSpec, observation: Obs, *, llm: Any, settings: Any, library: Iterable[Any], source: str,
             on_token: Any, rules: bool) -> GivenTask:
    if spec.checks is not None:
        checks, resolved, problems = selectors.resolve_checks([dict(c) for c in spec.checks], observation)
        selected = [r.line() for r in resolved]
        if problems:  # a selector that names nothing (or two objects alike) at this start: one line each
            return GivenTask(spec, None, "given", problems, selected=selected)
        proposal = _proposal(spec, checks, source)
        problems = cur.validate_proposal(proposal, observation, require_checks=False)
        return GivenTask(spec, None if problems else proposal, "given", problems, selected=selected)
    seen: list[str] = []  # the referring phrases the rules resolved, shown with the checks
    checks = checks_from_request(spec.description, observation, seen) if rules else None
    if checks is not None:
        proposal = _proposal(spec, checks, source)
        problems = cur.validate_proposal(proposal, observation)
        if not problems:
            return GivenTask(spec, proposal, "phrase_rules", selected=seen)
    if llm is not None and settings is not None:
        def derive() -> Any:
            return derive_words(spec.description, observation, llm=llm, settings=settings, library=library,
                                on_token=on_token, rules=rules)

        result = derive()
        calls = list(result.calls)
        k = settings.loop.words_agreement
        if k > 1 and result.proposal is not None and result.proposal.checks:
            result, calls, disagreement = _agreed(result, k, derive, observation)
            if disagreement:
                return GivenTask(spec, _proposal(spec, [], source), "none", problems=[disagreement], calls=calls)
        if result.proposal is not None and result.proposal.checks:
            derived = result.proposal
            checks = derived.checks
            proposal = _proposal(spec, checks, source)
            proposal.repairs = list(derived.repairs)
            if spec.difficulty is None:
                proposal.difficulty = max(derived.difficulty, _difficulty(spec, checks))
            return GivenTask(spec, proposal, "llm", calls=calls, selected=list(result.selected))
        return GivenTask(spec, _proposal(spec, [], source), "none", problems=list(result.problems), calls=calls)
    return GivenTask(spec, _proposal(spec, [], source), "none")


def _agreed(first: Any, k: int, derive: Callable[[], Any], observation: Obs) -> tuple[Any, list[LLMCall], str]:
    """`loop.words_agreement`: the words derived k times in all (the first given, `derive` for the rest), and the
    derivation that more than half of them mean (rvlab.goals.agreement.agree); a derivation with no valid checks
    means none. Returns the chosen result, every call, and '' or the one-line problem when no goal has that
    majority."""
    results = [first, *(derive() for _ in range(k - 1))]
    calls = [c for r in results for c in r.calls]
    goals = [to_dicts(r.proposal.checks) if r.proposal is not None and r.proposal.checks else [] for r in results]
    for i, goal in enumerate(goals):
        votes = sum(1 for other in goals if goal and other and agreement.agree(goal, other, observation))
        if votes * 2 > k:
            return results[i], calls, ""
    said = sum(1 for g in goals if g)
    return first, calls, (f"the {k} derivations of the words into checks disagree ({said} gave checks, no goal was "
                          f"meant by more than half; loop.words_agreement = {k})")


def _field(task_file: TaskFile, index: int, name: str, value: Any) -> str:
    """`FILE: scene` when task `index` inherited the file's value, else `FILE: tasks[i] (NAME).scene`."""
    inherited = not task_file.single and value == getattr(task_file, name)
    return f"{task_file.label}: {name}" if inherited else f"{task_file.where(index)}.{name}"


def check_scenes(task_file: TaskFile) -> None:
    """Refuse a task file whose scene (or a seed's layout of it) cannot be loaded, before a run directory or a
    world is made: one TaskFileError naming the file and the field. Tasks without a scene run in `sim.scene`,
    which the run's preflight checks as `--scene`."""
    from rvlab.sim.scene import SceneError, load_scene

    loaded: set[tuple[str, int | None]] = set()
    for i, spec in enumerate(task_file.tasks):
        for key, name in (((spec.scene, None), "scene"), ((spec.scene, spec.seed), "seed")):
            if spec.scene is None or key in loaded:
                continue
            try:
                load_scene(*key)
            except SceneError as exc:
                raise TaskFileError(f"{_field(task_file, i, name, getattr(spec, name))}: {exc}") from None
            loaded.add(key)


def scene_objects(scene: str) -> list[str]:
    """What a check may name in `scene` (its movable objects, then `box` if it has one), read from the scene
    file without a simulator; raises SceneError."""
    from rvlab.sim.scene import load_scene

    spec = load_scene(scene)
    return spec.object_names + (["box"] if spec.box is not None else [])


NO_LAYOUT = object()
"""`check_problems(layout=NO_LAYOUT)`: the layout a task will start from is not known here (an evaluation runs
each task at its own seeds), so nothing is judged that depends on where the objects stand."""


def check_problems(checks: list[dict[str, Any]], scene: str, layout: Any = NO_LAYOUT) -> list[str]:
    """What makes given checks unusable: in any layout of `scene`, an unknown check, argument or object, a
    value of the wrong kind (each problem names what is allowed); and, given the `layout` seed the task
    starts from (None: the scene's fixed layout), checks the goal solver proves cannot hold together there
    (`curriculum.unsatisfiable`). Other geometry is the run's to judge."""
    from rvlab.goals.observe import seeded_observation

    if any(isinstance(c, Mapping) and any(selectors.is_selector(v) or isinstance(v, list) and any(
            selectors.is_selector(x) for x in v) for v in c.values()) for c in checks):
        known = layout is not NO_LAYOUT  # else: selectors resolved on the scene's own layout for their form only
        checks, _, problems = selectors.resolve_checks(checks, seeded_observation(scene, layout if known else None),
                                                       layout_known=known)
        if problems:
            return problems
    problems = ck.validate_checks(checks, scene_objects(scene))[1]
    if problems or layout is NO_LAYOUT:
        return problems
    return cur.unsatisfiable(checks, seeded_observation(scene, layout))


def _starting_layout(index: int, spec: TaskSpec, default_seed: int | None, scene_reset: str | None) -> Any:
    """The seed of the layout task `index` starts from, or NO_LAYOUT when that is not known before the run:
    the scene is put back to its layout before every task unless it carries over, and then only the first
    task starts from it. `scene_reset` None: the caller does not say (nothing depends on a layout)."""
    if scene_reset is None or (scene_reset == "carry_over" and index > 0):
        return NO_LAYOUT
    return spec.seed if spec.seed is not None else default_seed


def check_given_checks(task_file: TaskFile, default_scene: str, default_seed: int | None = None,
                       scene_reset: str | None = None) -> None:
    """Refuse a task whose given checks no run could evaluate, or that the goal solver proves impossible in the
    layout it starts from, before anything is made (one TaskFileError naming the file, the task and the
    checks); tasks without a scene run in `default_scene` (sim.scene; when that does not load, the run's
    preflight says so as `--scene`), without a seed at `default_seed` (sim.seed)."""
    from rvlab.sim.scene import SceneError

    for i, spec in enumerate(task_file.tasks):
        if spec.checks is None:
            continue
        try:
            problems = check_problems(spec.checks, spec.scene or default_scene,
                                      _starting_layout(i, spec, default_seed, scene_reset))
        except SceneError:
            continue
        if problems:
            raise TaskFileError(f"{task_file.where(i)}.{problems[0]}")


def load_runnable(path: Any, default_scene: str, default_seed: int | None = None,
                  scene_reset: str | None = None) -> TaskFile:
    """A task file every task of which can start: read it, then refuse what would fail only once a run is
    made (an unknown scene, a check naming no predicate or object, given checks that cannot hold together).
    Raises TaskFileError with one line; `default_scene` and `default_seed` (sim.scene and sim.seed, checked by
    the run's preflight) are where tasks without their own run; `scene_reset` (loop.scene_reset) says which
    tasks start from their layout (None: not known, as in an evaluation; no goal is then judged on one)."""
    task_file = load_task_file(path)
    check_scenes(task_file)
    check_given_checks(task_file, default_scene, default_seed, scene_reset)
    return task_file


def describe_checks(checks: Iterable[Mapping[str, Any]]) -> str:
    """`on_top(a=cube_yellow, b=cube_blue); unchanged(except=[cube_yellow])`: checks as a person reads them."""
    parts = []
    for c in checks:
        args = ", ".join(f"{k}={_short(v)}" for k, v in c.items() if k != "check" and not (k == "tol" and v == ck.DEFAULT_TOL))
        parts.append(f"{c.get('check')}({args})")
    return "; ".join(parts) if parts else "(none)"


def _short(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)
