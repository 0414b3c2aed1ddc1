"""Composition figures agree with `rvlab skills deps` on the same library: the scripted stand-in's ladder library
composes 5 of its 9 learned skills, three levels deep, and each composed skill is much shorter than inlined."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from rvlab.cli import main
from rvlab.library.composition import code_lines, composition
from rvlab.library.store import SkillLibrary


def test_code_lines_skip_blank_lines_and_comments():
    assert code_lines("import math\n\n# why\n  # indented why\nx = 1  # trailing\n") == 2


@pytest.fixture(scope="module")
def ladder_home(tmp_path_factory):
    home = tmp_path_factory.mktemp("composition")
    out = io.StringIO()
    # the scripted planner's composition: every attempt planned (loop.reuse = plan; direct reuse would run the
    # covered rungs as calls of the skills learned before them, tests/test_loop_direct_reuse.py)
    with contextlib.redirect_stdout(out), pytest.MonkeyPatch.context() as patch:
        patch.setenv("RVLAB_LOOP__REUSE", "plan")
        assert main(["--home", str(home), "--llm", "scripted", "--auto", "--tasks", "9", "--json"]) == 0
    (home / "summary.json").write_text(out.getvalue())
    return home


def test_auto_json_summary_carries_the_library_composition(ladder_home):
    figures = json.loads((ladder_home / "summary.json").read_text())["composition"]
    assert (figures["learned"], figures["composed"], figures["max_depth"]) == (9, 5, 3)
    assert {s["ref"].split("@")[0] for s in figures["skills"]} >= {"build_staircase"}


def _depth(tree: dict) -> int:
    return 1 + max((_depth(c) for c in tree["calls"]), default=0)


def test_scripted_ladder_library_composes_five_of_nine_three_levels_deep(ladder_home, capsys):
    lib = SkillLibrary(ladder_home / "library")
    figures = composition(lib)
    learned = {r.name for r in lib.list() if r.provenance.source == "learned"}
    lib.close()
    assert (figures.learned, figures.composed, figures.max_depth) == (9, 5, 3)
    capsys.readouterr()
    for skill in figures.skills:
        assert main(["--home", str(ladder_home), "skills", "deps", skill.ref.split("@")[0], "--json"]) == 0
        tree = json.loads(capsys.readouterr().out)
        assert _depth(tree) == skill.depth
        assert set(skill.calls_learned) == {c["name"] for c in tree["calls"]} & learned
        assert skill.inlined_lines > 2 * skill.own_lines


def test_report_shows_the_same_composition_as_the_library(ladder_home, capsys):
    """`rvlab report` on the run that built the library gives the figures `skills deps` agrees with above."""
    run = next((ladder_home / "runs").iterdir())
    capsys.readouterr()
    assert main(["--home", str(ladder_home), "report", str(run), "--out", str(ladder_home / "report"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    figures = data["sets"][0]["aggregate"]["reuse"]["composition"]
    assert (figures["learned"], figures["composed"], figures["max_depth"]) == (9, 5, 3)
    text = (ladder_home / "report" / "report.md").read_text()
    assert "learned skills calling a learned skill" in text and "55.6% (5/9), call trees up to 3 levels" in text


def test_each_stored_skill_names_the_learned_skills_it_calls_and_took_a_free_name(ladder_home):
    """What storing reads from the library: which learned skills the verified code calls (the task's
    `calls_learned`, what reuse is counted by) and which names are taken (a new skill never clashes)."""
    tasks = json.loads((ladder_home / "summary.json").read_text())["tasks"]
    lib = SkillLibrary(ladder_home / "library")
    learned = [r for r in lib.list() if r.provenance.source == "learned"]
    seeds = {r.name for r in lib.list() if r.provenance.source != "learned"}
    lib.close()
    names = [r.name for r in learned]
    assert len(names) == len(set(names)) == 9 and not set(names) & seeds
    calls = [t["calls_learned"] for t in tasks if t["success"]]
    assert sum(bool(c) for c in calls) == 5  # the five composed skills, each calling what an earlier rung stored
    stored_before: set[str] = set()
    for task in tasks:
        assert set(task["calls_learned"]) <= stored_before, task["name"]
        stored_before |= {task["skill"].split("@")[0]} if task.get("skill") else set()
