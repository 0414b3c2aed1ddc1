"""Tasks solved by the library at work: a stored skill that calls a learned skill, or code that did what a
library skill already does (not stored, `same_as`). The composition rate over stored skills cannot see the
second kind, since such tasks add no skill."""

from __future__ import annotations

from rvlab.runs.reuse import solved_by_reuse, sum_solved_by_reuse
from rvlab.runs.report import _solved_cell

COMPOSITION = {"learned": 3, "composed": 1, "skills": [{"ref": "pyramid@1", "calls_learned": ["row"]}]}
TASKS = [
    {"name": "row_task", "success": True, "skill": "row@1", "same_as": ""},
    {"name": "pyramid_task", "success": True, "skill": "pyramid@1", "same_as": ""},
    {"name": "square_task", "success": True, "skill": "pyramid@1", "same_as": "pyramid@1"},
    {"name": "failed_task", "success": False, "skill": None, "same_as": ""},
]


def test_counts_composed_and_existing_skills_among_verified_tasks_only():
    solved = solved_by_reuse(TASKS, COMPOSITION)
    assert solved == {"verified": 3, "by_composed_skill": 1, "by_existing_skill": 1,
                      "tasks": ["pyramid_task", "square_task"], "directly": 0}
    assert _solved_cell(solved) == "2/3 (1 by a composed skill, 1 by an existing one)"


def test_without_composed_skills_only_same_behaviour_counts_and_runs_add_up():
    alone = solved_by_reuse(TASKS, None)
    assert (alone["by_composed_skill"], alone["by_existing_skill"]) == (0, 1)
    total = sum_solved_by_reuse([alone, solved_by_reuse(TASKS, COMPOSITION)])
    assert (total["verified"], total["by_composed_skill"], total["by_existing_skill"]) == (6, 1, 2)
    assert _solved_cell({"verified": 0}) == "-"


def test_tasks_direct_reuse_verified_are_counted_and_shown():
    tasks = TASKS + [{"name": "row_again", "success": True, "skill": "row@1", "same_as": "row@1", "reused": "row@1",
                      "reuse_verified": True},
                     {"name": "row_planned", "success": True, "skill": "row@2", "same_as": "", "reused": "row@1",
                      "reuse_verified": False}]
    solved = solved_by_reuse(tasks, COMPOSITION)
    assert (solved["verified"], solved["by_existing_skill"], solved["directly"]) == (5, 2, 1)
    assert _solved_cell(solved).endswith(", 1 by direct reuse with no planner call")
    assert sum_solved_by_reuse([solved, solved])["directly"] == 2


def test_the_report_task_table_names_what_direct_reuse_called():
    from rvlab.runs.report import _skill_cell

    assert _skill_cell({"skill": "row@1", "reused": "row@1", "reuse_verified": True}) == "row@1; reused: row@1"
    assert _skill_cell({"skill": "row@2", "reused": "row@1", "reuse_verified": False}) == (
        "row@2; reused: row@1 (failed, then planned)")
    assert _skill_cell({"skill": "row@2", "reused": ""}) == "row@2"
