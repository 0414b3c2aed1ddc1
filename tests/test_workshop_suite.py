"""The held-out suite `scenes/suites/workshop.toml`: composites of the drawer, lid, push and turn skills with
pick-and-place on the workshop scene. It loads as a suite of 12+ tasks, all on the workshop scene; every check
validates against the scene's objects and names only the scene's drawer and lidded box; every task is valid for
its layout's real first observation (pybullet, fixtures and joint states included) and not done before anything
moves; every task asks for at least one articulated predicate (a joint, an inside or a yaw), so pick-and-place
alone cannot pass it; the spots that only a relation fixes are in reach and clear of the fixtures and of what
stays put; and no prompt, example or agent module names one of its tasks.

Why the geometry test: the suite was written before any run and never changed after, so a goal the arm cannot
reach or a spot that overlaps the cabinet would be a held-out task nobody can ever pass; this says so from the
layout alone, without running rvlab on the suite.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import pytest

from rvlab.goals import vocabulary as ck
from rvlab.goals import predicates as registry
from rvlab.goals.predicates_articulated import VOCABULARY as ARTICULATED
from rvlab.goals.predicates_relational import target_xy
from rvlab.sim.fixtures import LID_LIP
from rvlab.sim.scene import SceneSpec, load_scene
from rvlab.tasks.taskfile import TaskSpec, load_task_file
from suite_support import REPO, assert_held_out, assert_no_solution_in, assert_suite_found, \
    assert_valid_and_not_done

SUITE_PATH = REPO / "scenes" / "suites" / "workshop.toml"
SUITE = load_task_file(SUITE_PATH)
TASKS: dict[str, TaskSpec] = {t.name: t for t in SUITE.tasks}
NAMES = list(TASKS)
REACH = 0.75  # m from the robot's base (the origin) to an object's centre
RELATIONAL = ("offset", "beside", "between")


def _normalised(task: TaskSpec) -> list[dict[str, Any]]:
    spec = load_scene(task.scene, seed=task.seed)
    out = []
    for c in task.checks or []:
        n, problems = ck.normalize_check(c, spec.object_names)
        assert problems == [], (task.name, c, problems)
        out.append(n)
    return out


def test_suite_loads_with_twelve_or_more_workshop_tasks():
    assert_suite_found("workshop", SUITE, SUITE_PATH)
    assert_no_solution_in(SUITE_PATH)
    assert {t.scene for t in SUITE.tasks} == {"workshop"}
    assert all(t.checks for t in SUITE.tasks)  # every task is judged by checks, none critic-only
    assert any(t.seed is not None for t in SUITE.tasks) and any(t.seed is None for t in SUITE.tasks)


@pytest.mark.parametrize("name", NAMES)
def test_every_check_validates_against_the_scene_and_names_its_fixtures(name):
    task = TASKS[name]
    spec = load_scene(task.scene, seed=task.seed)
    checks, problems = ck.validate_checks(task.checks, spec.object_names)
    assert problems == [] and len(checks) == len(task.checks)
    fixtures = {f.name for f in spec.fixtures}
    for c in _normalised(task):
        for arg in registry.REGISTRY[c["check"]].args:
            if arg.kind == "fixture" and arg.name in c:
                assert c[arg.name] in fixtures, (name, c)


@pytest.mark.parametrize("name", NAMES)
def test_every_task_uses_an_articulated_predicate(name):
    used = {registry.REGISTRY[c["check"]].vocabulary for c in _normalised(TASKS[name])}
    assert ARTICULATED in used, name


@pytest.mark.parametrize("name", NAMES)
def test_every_task_is_valid_on_its_layout_and_not_done_yet(name):
    assert_valid_and_not_done(TASKS[name])


# ------------------------------------------------------------------------------------------ geometry

def _rect(cx: float, cy: float, hx: float, hy: float, yaw: float) -> list[tuple[float, float]]:
    c, s = math.cos(yaw), math.sin(yaw)
    return [(cx + c * dx - s * dy, cy + s * dx + c * dy) for dx, dy in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]


def _overlap(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> bool:
    """Two convex polygons overlap unless an edge normal of one separates them (separating axes)."""
    for poly in (a, b):
        for i in range(len(poly)):
            (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % len(poly)]
            nx, ny = y1 - y2, x2 - x1
            pa = [nx * x + ny * y for x, y in a]
            pb = [nx * x + ny * y for x, y in b]
            if max(pa) <= min(pb) or max(pb) <= min(pa):
                return False
    return True


def _fixture_footprints(spec: SceneSpec) -> dict[str, list[tuple[float, float]]]:
    """Each fixture's footprint: a cabinet with its drawer pulled fully out and its handle; a chest with its lid's
    lip."""
    out = {}
    for d in spec.drawers:
        cx, cy = d.footprint_centre()
        depth = d.size[0] + d.limits[1] + d.handle_size[0]
        out[d.name] = _rect(cx, cy, depth / 2, d.size[1] / 2, d.yaw)
    for b in spec.lid_boxes:
        ox, oy = b.outer_size
        out[b.name] = _rect(b.position[0], b.position[1], ox / 2 + LID_LIP, oy / 2, b.yaw)
    return out


def _object_rect(o: dict[str, Any]) -> list[tuple[float, float]]:
    return _rect(o["position"][0], o["position"][1], o["size"][0] / 2, o["size"][1] / 2, float(o.get("yaw", 0.0)))


@pytest.mark.parametrize("name", [n for n in NAMES if any(c["check"] in RELATIONAL for c in TASKS[n].checks)])
def test_relational_spots_are_in_reach_and_clear(name):
    """The spot each relational check fixes (in check order, each on the state the earlier ones left) is within
    reach and overlaps neither a fixture (its drawer counted pulled out) nor an object the task leaves put."""
    from rvlab.goals.observe import scene_observation

    task = TASKS[name]
    spec = load_scene(task.scene, seed=task.seed)
    start = scene_observation(spec)
    state = copy.deepcopy(start)
    checks = _normalised(task)
    moved = {c[k] for c in checks if c["check"] != "unchanged" for k in ("obj", "a") if k in c
             and c[k] in start["objects"]}
    fixtures = _fixture_footprints(spec)
    for c in checks:
        if c["check"] not in RELATIONAL:
            continue
        x, y = target_xy(c, state, start)
        state["objects"][c["obj"]]["position"][:2] = [x, y]
        assert math.hypot(x, y) <= REACH, (name, c["obj"], [x, y])
        spot = _object_rect(state["objects"][c["obj"]])
        for fixture, footprint in fixtures.items():
            assert not _overlap(spot, footprint), f"{name}: {c['obj']} at {[x, y]} overlaps {fixture}"
        for other, o in state["objects"].items():
            if other != c["obj"] and (other not in moved or other in {c.get("ref"), c.get("a"), c.get("b")}):
                assert not _overlap(spot, _object_rect(o)), f"{name}: {c['obj']} at {[x, y]} overlaps {other}"


def test_every_object_and_fixture_of_the_suites_layouts_is_in_reach():
    for seed in sorted({t.seed for t in SUITE.tasks}, key=lambda s: -1 if s is None else s):
        spec = load_scene("workshop", seed=seed)
        for o in spec.objects:
            assert math.hypot(*o.position) <= REACH, (seed, o.name)
        for f in spec.fixtures:
            assert math.hypot(*f.position) <= REACH, (seed, f.name)


# ------------------------------------------------------------------------------------------ held out

def test_no_prompt_or_agent_names_a_suite_task():
    prompts = [p for p in (REPO / "prompts").rglob("*") if p.is_file()] + [REPO / "rvlab" / "agents" / "prompts.py"]
    for path in prompts:
        text = path.read_text(encoding="utf-8", errors="replace")
        for task in NAMES:
            assert task not in text, f"{path} names the suite task {task}"
    assert_held_out(SUITE)  # every agent module too, and no check target
