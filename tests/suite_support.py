"""Shared helpers for the held-out suites' tests (no tests here): a scene's first observation, a task prepared
the way a run prepares it, a sandbox lab that runs a test-only reference skill, and the held-out grep (no
prompt or agent module may name a suite task or one of its targets).

The reference skills live in the suites' test files and nowhere else: suites are held-out data the prompts
never see.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Iterable

import pytest

from rvlab.agents import curriculum as cur
from rvlab.goals import vocabulary as ck
from rvlab.tasks import given
from rvlab.tasks.taskfile import TaskFile, TaskSpec

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SCENE = "tabletop"
SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")


def scene_of(task: TaskSpec) -> str:
    return task.scene or DEFAULT_SCENE


_OBS: dict[tuple[str, int | None], dict[str, Any]] = {}


def initial_observation(scene: str, seed: int | None = None) -> dict[str, Any]:
    """The scene's observation before anything moved (its fixed layout, or the seed's)."""
    if (scene, seed) not in _OBS:
        from rvlab.sim.world import World

        world = World(scene, seed=seed)
        try:
            _OBS[(scene, seed)] = world.observation()
        finally:
            world.close()
    return _OBS[(scene, seed)]


def task_observation(task: TaskSpec) -> dict[str, Any]:
    return initial_observation(scene_of(task), task.seed)


def prepared(task: TaskSpec) -> given.GivenTask:
    return given.prepare(task, task_observation(task), source="suite")


def assert_suite_found(name: str, suite: TaskFile, path: Path) -> None:
    """`name` resolves to the suite's file, which has a name, a description, 12+ tasks and no name twice."""
    from rvlab.tasks.suites import resolve_suite

    assert resolve_suite(name) == path.resolve()
    assert suite.name == name and suite.description
    assert len(suite.tasks) >= 12
    names = [t.name for t in suite.tasks]
    assert len(names) == len(set(names))


def assert_valid_and_not_done(task: TaskSpec) -> list[dict[str, Any]]:
    """The task's checks (given, or from the phrase rules) validate against its scene and are not met before
    anything moves; returns them."""
    obs = task_observation(task)
    if task.checks is not None:
        proposal = cur.TaskProposal(name=task.name, description=task.description,
                                    success_criteria=task.success_criteria, checks=[dict(c) for c in task.checks],
                                    difficulty=task.difficulty or 1)
        assert cur.validate_proposal(proposal, obs) == []
        checks = proposal.checks
    else:
        # no checks on purpose: the description must be one the phrase rules turn into checks
        checks = cur.checks_from_request(task.description, obs)
        assert checks, f"the phrase rules give no checks for {task.description!r}"
    prep = prepared(task)
    assert prep.problems == [] and prep.proposal is not None
    assert prep.checks_origin == ("given" if task.checks is not None else "phrase_rules")
    assert prep.proposal.checks == checks
    results = ck.evaluate_all(checks, obs, obs)
    assert not all(r.passed for r in results), f"{task.name} is already done in the initial scene"
    assert any(ck.PREDICATES[c["check"]].goal for c in checks)
    return checks


class Lab:
    """One world and one sandbox runner per (scene, seed), reset before every run of the reference skill."""

    def __init__(self, reference_skill: str) -> None:
        self.reference_skill = reference_skill
        self.worlds: dict[tuple[str, int | None], Any] = {}
        self.runners: dict[tuple[str, int | None], Any] = {}

    def run(self, scene: str, moves: list[dict[str, Any]], seed: int | None = None):
        from rvlab.config import SandboxSettings
        from rvlab.sandbox.runner import SandboxRunner
        from rvlab.sandbox.sources import DirectorySkillSource, seed_skills_dir
        from rvlab.sim.world import World

        key = (scene, seed)
        if key not in self.worlds:
            self.worlds[key] = World(scene, seed=seed)
            self.runners[key] = SandboxRunner(self.worlds[key], SandboxSettings(),
                                              DirectorySkillSource(seed_skills_dir()))
        self.worlds[key].reset()
        return self.runners[key].run(self.reference_skill, {"moves": moves})

    def close(self) -> None:
        for runner in self.runners.values():
            runner.close()
        for world in self.worlds.values():
            world.close()


def lab_fixture(reference_skill: str):
    """A module-scoped `lab` fixture running `reference_skill` (assign it to `lab` in a suite's test module)."""
    @pytest.fixture(scope="module")
    def lab():
        lab = Lab(reference_skill)
        yield lab
        lab.close()

    return lab


def assert_off_ladder(names: Iterable[str], other_suites: Iterable[str] = ()) -> None:
    """No name is a ladder task or starts with one, and none is a task of the named other suites."""
    from rvlab.agents.ladder import LADDER
    from rvlab.tasks.taskfile import load_task_file

    ladder = [key for key, _ in LADDER]
    others = {t.name for s in other_suites for t in load_task_file(REPO / "scenes" / "suites" / f"{s}.toml").tasks}
    for name in names:
        assert name not in ladder and not any(name.startswith(key) for key in ladder), name
        assert name not in others, name


def assert_no_solution_in(path: Path) -> None:
    """The suite file itself carries no solution (no skill code, no skills.call)."""
    text = path.read_text(encoding="utf-8")
    assert "skills.call" not in text and "def run" not in text


def assert_reference_passes(lab: Lab, task: TaskSpec, moves: list[dict[str, Any]]) -> None:
    """The reference moves, run in the sandbox, pass every check of the task and report success."""
    checks = prepared(task).proposal.checks
    result = lab.run(scene_of(task), moves, task.seed)
    assert result.ended == "returned", (result.error, result.logs)
    results = ck.evaluate_all(checks, result.pre, result.post)
    assert all(r.passed for r in results), ck.format_results(results) + "\n" + "\n".join(result.logs)
    assert result.returned is True, result.logs  # every move landed within 1 cm as well


def assert_table_target_clear(obs: dict[str, Any], checks: list[dict[str, Any]], obj: str,
                              xy: list[float] | tuple[float, float], moved: set[str] | None = None) -> None:
    """A spot on the table for `obj` inside the workspace, with the open fingers' clearance (3 cm along x,
    5 cm along y) from every object the task leaves where it is (all but `moved`, by default the objects
    the checks move), and clear of the box."""
    x, y = xy
    moved = set(ck.moved_objects(checks)) if moved is None else moved
    cx, cy = cur.FINGER_CLEARANCE
    hx, hy = ck.half_extents_xy(obs["objects"][obj])
    assert cur.WORKSPACE_X[0] + hx <= x <= cur.WORKSPACE_X[1] - hx, (obj, x)
    assert cur.WORKSPACE_Y[0] + hy <= y <= cur.WORKSPACE_Y[1] - hy, (obj, y)
    for other, o in obs["objects"].items():
        if other in moved or other == obj:
            continue
        ox, oy = o["position"][:2]
        wx, wy = ck.half_extents_xy(o)
        assert abs(x - ox) >= hx + wx + cx - 1e-9 or abs(y - oy) >= hy + wy + cy - 1e-9, \
            f"{obj} target {[x, y]} is too close to {other} at {[ox, oy]}"
    box = obs.get("box")
    if box and not any(c["check"] == "in_box" and c["obj"] == obj for c in checks):
        bx, by = box["position"][:2]
        bhx, bhy = box["size"][0] / 2 + cur.BOX_WALL, box["size"][1] / 2 + cur.BOX_WALL
        assert abs(x - bx) >= bhx + hx + cx - 1e-9 or abs(y - by) >= bhy + hy + cy - 1e-9, \
            f"{obj} target {[x, y]} is too close to the box"


# -------------------------------------------------------------------------------------------- held out

def scanned_files() -> list[Path]:
    """Everything the model can be shown: the prompts and the agent modules that write its messages."""
    files = [p for p in (REPO / "prompts").rglob("*") if p.is_file()]
    files += sorted((REPO / "rvlab" / "agents").rglob("*.py"))
    assert files
    return files


def number_pattern(v: float) -> str:
    """A regex for v as people write it: 0.35, 0.350, .35 not; the sign kept."""
    text = f"{abs(v):.6f}".rstrip("0")
    whole, frac = text.split(".")
    sign = "-" if v < 0 else ""
    return sign + re.escape(whole) + (rf"\.{frac}0*" if frac else r"(?:\.0*)?")


def pair_pattern(x: float, y: float) -> str:
    return rf"(?<![\d.]){number_pattern(x)}\s*,\s*{number_pattern(y)}(?!\.?\d)"


def check_targets(suite: TaskFile) -> set[tuple[float, float]]:
    """Every xy a suite's checks name."""
    out: set[tuple[float, float]] = set()
    for task in suite.tasks:
        for c in prepared(task).proposal.checks:
            for key in ("xy", "xyz"):
                if key in c:
                    out.add((float(c[key][0]), float(c[key][1])))
    return out


def assert_held_out(suite: TaskFile) -> None:
    """No prompt or agent module names one of the suite's tasks or check targets, or quotes a task's words
    (anywhere in it, docstrings included: an example is copied from there next)."""
    texts = {p: p.read_text(encoding="utf-8", errors="replace") for p in scanned_files()}
    targets = check_targets(suite)
    for path, text in texts.items():
        lowered = " ".join(text.lower().split())
        for task in suite.tasks:
            assert not re.search(rf"\b{re.escape(task.name)}\b", text), f"{path} names the suite task {task.name}"
            assert " ".join(task.description.lower().split()) not in lowered, f"{path} quotes the task {task.name}"
        for x, y in targets:
            match = re.search(pair_pattern(x, y), text)
            assert match is None, f"{path} contains the suite target {[x, y]}: {match.group(0)!r}"
