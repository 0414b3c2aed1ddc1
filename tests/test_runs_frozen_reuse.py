"""A run that stores nothing (`--no-store`, a frozen library under evaluation) still shows the library at work:
a verified task whose code calls a learned skill counts as solved by reuse (`calls_learned`), and one whose code
does what a library skill does counts as solved by that skill (`same_as`), although nothing is stored.

Uses the `scripted` backend (a labelled stand-in, not an LLM): its line skill is learned in a first run, and its
pyramid code calls that skill when the library lists it."""

from __future__ import annotations

import json

import pytest
from inprocess import run_rvlab

from rvlab.runs.reuse import solved_by_reuse


def auto(home, *args: str) -> dict:
    # the scripted planner's skills, every attempt planned (loop.reuse = plan): direct reuse of what the first run
    # learned would solve the frozen run's tasks without the planner (tests/test_loop_direct_reuse.py)
    code, out, err = run_rvlab(["--auto", "--llm", "scripted", "--json", "--home", str(home), *args],
                               {"RVLAB_LOOP__REUSE": "plan"})
    assert code == 0, err[-2000:]
    return json.loads(out)


def skills_of(home) -> set[str]:
    return {p.name for p in (home / "library" / "skills").iterdir()}


@pytest.mark.timeout(600)
def test_a_run_that_stores_nothing_counts_the_learned_skills_its_verified_code_calls(tmp_path):
    home = tmp_path / "home"
    first = auto(home, "--tasks", "4")
    line = first["tasks"][3]["skill"]
    assert line and line.split("@")[0] in skills_of(home)
    before = skills_of(home)
    frozen = auto(home, "--tasks", "5", "--no-store")
    assert skills_of(home) == before  # nothing stored
    by_name = {t["name"]: t for t in frozen["tasks"]}
    pyramid = by_name["pyramid_of_three_cubes"]
    assert pyramid["success"] and not pyramid["skill"] and not pyramid["same_as"]
    assert pyramid["calls_learned"] == [line.split("@")[0]]
    # the first four tasks are done by the skills learned for them: solved by those skills, still not stored
    assert all(by_name[t["name"]]["same_as"] == t["skill"] for t in first["tasks"])
    assert frozen["solved_by_reuse"]["by_composed_skill"] == 1
    assert frozen["solved_by_reuse"]["by_existing_skill"] == 4


def test_calls_learned_counts_a_task_as_composed_without_a_stored_skill():
    tasks = [{"name": "a", "success": True, "skill": None, "same_as": "", "calls_learned": ["row"]},
             {"name": "b", "success": True, "skill": None, "same_as": "", "calls_learned": []},
             {"name": "c", "success": False, "skill": None, "same_as": "", "calls_learned": ["row"]}]
    assert solved_by_reuse(tasks, None) == {"verified": 2, "by_composed_skill": 1, "by_existing_skill": 0,
                                            "tasks": ["a"], "directly": 0}
