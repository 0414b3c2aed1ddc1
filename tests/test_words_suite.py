"""The held-out words suite `scenes/suites/words.toml`: tasks given only as words, each with a hidden judge.

It loads, has at least 36 phrasings on all three scenes, every judge validates against its scene and seed, is
not met before anything moves, is not proven impossible, and has a final state that meets it (the solver's
placement, or a hand-placed one where the solver leaves the goal to the skill). Every judge keeps the objects
the person did not mention (`unchanged`) unless the task moves every object. No prompt or agent module names a
words task or quotes one of its phrasings, and no task carries its judge into the TaskSpec a
run is handed.

Nothing here runs rvlab on the suite's words: no phrase rule or model sees them.
"""

from __future__ import annotations

import re
from collections import Counter
from typing import Any

import pytest

from rvlab.goals import vocabulary as ck
from rvlab.goals.observe import moved_to, seeded_observation
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.solver import conflict, solve
from rvlab.tasks.taskfile import TaskSpec, load_task_file
from suite_support import REPO, scanned_files

SUITE_PATH = REPO / "scenes" / "suites" / "words.toml"
SUITE = load_task_file(SUITE_PATH)
TASKS: dict[str, TaskSpec] = {t.name: t for t in SUITE.tasks}
SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")

# Final states for the judges the solver leaves to the skill: centre positions a person would accept.
HAND_PLACED: dict[str, dict[str, list[float]]] = {
    "w_hold_blue_up": {"cube_blue": [0.45, 0.0, 0.11]},
    "w_red_next_to_yellow": {"cube_red": [0.525, 0.08, 0.025]},
    "wc_black_left_of_white": {"cylinder_black": [0.60, 0.12, 0.025]},
    "wc_green_away_10cm": {"cube_green": [0.65, -0.15, 0.025]},
}


def _scene(task: TaskSpec) -> str:
    return task.scene or SUITE.scene or "tabletop"


def _judge(name: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    task = TASKS[name]
    obs = seeded_observation(_scene(task), task.seed)
    checks, problems = ck.validate_checks(SUITE.judges[name], list(obs["objects"]))
    assert problems == [], (name, problems)
    return checks, obs


def test_the_suite_is_big_enough_and_covers_every_scene():
    assert SUITE.name == "words" and len(SUITE.tasks) >= 36
    scenes = Counter(_scene(t) for t in SUITE.tasks)
    assert set(scenes) == set(SCENES) and min(scenes.values()) >= 10, scenes
    assert set(SUITE.judges) == set(TASKS)  # every task has a judge ...
    assert all(t.checks is None for t in SUITE.tasks)  # ... and rvlab is given words only
    assert sum(t.seed is not None for t in SUITE.tasks) >= 6  # some on randomised layouts


@pytest.mark.parametrize("name", list(TASKS))
def test_every_judge_is_valid_not_done_and_satisfiable(name):
    checks, obs = _judge(name)
    assert not ck.all_passed(ck.evaluate_all(checks, obs, obs)), f"{name}: the judge holds before anything moves"
    assert conflict(checks, obs) is None, name
    solution = solve(checks, obs)
    targets = HAND_PLACED.get(name) or solution.targets
    assert targets, f"{name}: the solver leaves it to the skill ({solution.notes}); give a hand-placed final state"
    results = ck.evaluate_all(checks, obs, moved_to(obs, targets))
    assert ck.all_passed(results), (name, ck.format_results(results, only_failed=True))


@pytest.mark.parametrize("name", list(TASKS))
def test_every_judge_keeps_what_the_person_did_not_mention(name):
    checks, obs = _judge(name)
    moved = set(ck.moving_objects(checks))
    if moved >= set(obs["objects"]):
        return  # the task moves every object: nothing is left to keep
    kept = [c for c in checks if c["check"] == "unchanged"]
    assert kept, f"{name}: no unchanged check"
    for obj in set(obs["objects"]) - moved:
        assert any(REGISTRY["unchanged"].keeps(c, obj) for c in kept) or obj in _supports(checks), (name, obj)


def _supports(checks: list[dict[str, Any]]) -> set[str]:
    """Objects a judge reads but does not move (a support, a row's reference)."""
    out: set[str] = set()
    for c in checks:
        for key in ("b", "objs"):
            value = c.get(key)
            out |= set(value if isinstance(value, list) else [value] if isinstance(value, str) else [])
    return out


def _code_files() -> list:
    """Every prompt and every module of rvlab (not only what the model is shown): a rule, an example, a
    docstring or a message that quotes a held-out task tunes to it wherever it stands, and a docstring is
    where an example is copied from next."""
    return sorted({*scanned_files(), *(REPO / "rvlab").rglob("*.py")})


def test_no_prompt_or_module_names_a_words_task_or_quotes_it():
    """Whole text, docstrings and comments included. (The judges' spots are round numbers a prompt's own
    examples may use too, so they are not grepped.)"""
    for path in _code_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        lowered = " ".join(text.lower().split())
        for task in SUITE.tasks:
            assert not re.search(rf"\b{re.escape(task.name)}\b", text), f"{path} names the words task {task.name}"
            assert task.description.lower() not in lowered, f"{path} quotes the phrasing of {task.name}"


def test_the_judge_never_rides_on_the_task():
    for task in SUITE.tasks:
        data = task.to_dict()
        assert "judge" not in data and SUITE.judges[task.name] not in data.values()
        assert TaskSpec.from_dict(data | {"judge": SUITE.judges[task.name]}).to_dict() == data
