"""Goals the solver proves impossible are refused where a task enters, before anything runs, naming the checks
in conflict: the curriculum's validation (and its re-ask), a given task's checks before the run (task files,
`rvlab solve --checks`), and the lab's checks editor. Only a proof refuses: a goal drawn with a witness (or one
the solver solves, or leaves to the skill) is never refused, and the refusal names exactly the solver's
conflict. The two contradictions of issue 29 (a swap written as A on B with B on A; a lift written as on the
table at a height) are drawn on any objects of any seeded layout, alone and among a satisfiable goal's checks.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rvlab.agents import curriculum as cur
from rvlab.goals.generate import SCENES, draw_goal
from rvlab.goals.observe import seeded_observation
from rvlab.goals.solver import conflict, solve
from rvlab.tasks.given import check_problems
from rvlab.tui.checks_text import vocabulary_problems
from test_agents_support import FakeLLM, scripted_settings

QUICK = settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))


def _swap(a: str, b: str) -> list[dict]:
    return [{"check": "on_top", "a": a, "b": b}, {"check": "on_top", "a": b, "b": a}]


def _lift(obj: str, z: float) -> list[dict]:
    return [{"check": "on_table", "obj": obj}, {"check": "height_of", "obj": obj, "z": z}]


@st.composite
def contradictions(draw) -> tuple[str, int, dict, list[dict]]:
    """(scene, seed, its observation, a contradiction of issue 29 on objects drawn from it)."""
    scene = draw(st.sampled_from(SCENES))
    seed = draw(st.integers(0, 999_999))
    obs = seeded_observation(scene, seed)
    names = sorted(obs["objects"])
    a = draw(st.sampled_from(names))
    if draw(st.booleans()):
        b = draw(st.sampled_from([n for n in names if n != a]))
        return scene, seed, obs, _swap(a, b)
    rest = obs["objects"][a]["size"][2] / 2  # resting on the table, the centre is this high
    z = draw(st.floats(rest + 0.03, 0.5))  # beyond both checks' tolerances (1 cm each)
    return scene, seed, obs, _lift(a, round(z, 3))


# --------------------------------------------------------------------------------------- soundness

# 100 draws in CI; `rvlab bench planner --draws 2000` holds the large numbers
@settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.randoms(use_true_random=False))
def test_a_satisfiable_drawn_goal_is_never_refused_and_a_refusal_is_the_solvers_proof(rng):
    draw = draw_goal(rng)
    found = conflict(draw.checks, draw.observation)
    solution = solve(draw.checks, draw.observation)
    if draw.witness is not None or solution.status in ("solved", "left_to_skill"):
        assert found is None, (draw.to_dict(), found)
        assert check_problems(draw.checks, draw.scene, draw.seed) == []  # a task file's or --checks' path
        assert vocabulary_problems(draw.checks, draw.observation)[1] == []  # the lab's editor
    else:
        assert solution.status == "unsatisfiable"
        assert found is None if not solution.conflicts else list(found.checks) == solution.conflicts


# ---------------------------------------------------------------------------------- the contradictions

@QUICK
@given(contradictions())
def test_the_two_contradictions_are_refused_on_any_objects_naming_both_checks(case):
    scene, seed, obs, checks = case
    found = conflict(checks, obs)
    assert found is not None and found.checks == (0, 1)
    (problem,) = check_problems(checks, scene, seed)
    assert problem == found.text and "checks[0]" in problem and "checks[1]" in problem
    assert vocabulary_problems(checks, obs)[1] == [found.text]
    assert cur.validate_proposal(_proposal(checks), obs) == [found.text]


@QUICK
@given(contradictions(), st.randoms(use_true_random=False))
def test_a_contradiction_among_a_satisfiable_goals_checks_is_still_refused(case, rng):
    scene, _, _, added = case  # the scene's names are the same in every layout
    draw = _witness_goal(rng, scene)
    checks = draw.checks + added
    found = conflict(checks, draw.observation)
    assert found is not None, (draw.to_dict(), added)
    # the drawn checks alone hold in the witness: any proof involves one of the added ones
    assert set(found.checks) & {len(draw.checks), len(draw.checks) + 1}, (found, checks)


def test_a_conflict_is_named_only_where_the_checks_are_valid():
    obs = seeded_observation("tabletop", None)
    assert conflict([{"check": "on_top", "a": "cube_nowhere", "b": "cube_red"}], obs) is None
    assert conflict([], obs) is None


# ------------------------------------------------------------------------------------------ where refused

def test_the_curriculum_re_asks_with_the_conflict_named():
    obs = seeded_observation("tabletop", None)
    a, b = sorted(obs["objects"])[:2]
    bad = {"name": "swap_them", "description": "swap", "success_criteria": "swapped", "checks": _swap(a, b),
           "difficulty": 3, "required_skills": []}
    good = dict(bad, name="one_on_the_other", checks=_swap(a, b)[:1])
    llm = FakeLLM({"curriculum": [json.dumps(bad), json.dumps(good)]})
    result = cur.Curriculum(llm, scripted_settings()).propose(obs, [], [], [])
    assert result.ok and result.proposal.name == "one_on_the_other" and len(result.calls) == 2
    expected = conflict(_swap(a, b), obs)
    assert result.rejected == [[expected.text]]
    assert expected.text in llm.prompts[1][1]  # the model is told which checks clash


def _rvlab(*args: str, home: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rvlab", *args, "--home", str(home), "--llm", "scripted"],
                          capture_output=True, text=True, timeout=300)


def _no_run_dir(home: Path) -> bool:
    return not (home / "runs").exists() or not any((home / "runs").iterdir())


def test_solve_refuses_checks_that_cannot_hold_together_before_anything_runs(tmp_path):
    checks = _lift("cube_blue", 0.1)
    out = _rvlab("solve", "hold it 10 cm above the table", "--checks", json.dumps(checks), home=tmp_path)
    assert out.returncode == 2 and _no_run_dir(tmp_path), out.stderr[-2000:]
    (line,) = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert "--checks" in line and "checks[0]" in line and "checks[1]" in line


TASKS = """[[tasks]]
name = "fine"
description = "blue in the box"
checks = [{{check = "in_box", obj = "cube_blue"}}]

[[tasks]]
name = "swap"
description = "swap red and green"
checks = [{checks}]
"""


def test_a_task_file_with_an_impossible_goal_is_refused_and_so_is_its_dry_run(tmp_path):
    swap = ", ".join("{" + ", ".join(f'{k} = "{v}"' for k, v in c.items()) + "}"
                     for c in _swap("cube_red", "cube_green"))
    path = tmp_path / "tasks.toml"
    path.write_text(TASKS.format(checks=swap))
    for extra in ((), ("--dry-run",)):
        out = _rvlab("--auto", "--task-file", str(path), *extra, home=tmp_path / "home")
        assert out.returncode == 2 and _no_run_dir(tmp_path / "home"), out.stderr[-2000:]
        (line,) = [ln for ln in out.stderr.splitlines() if ln.strip()]
        assert str(path.name) in line and "tasks[1] (swap)" in line and "checks[0]" in line and "checks[1]" in line


def test_a_goal_is_judged_before_the_run_only_on_the_layout_its_task_starts_from():
    """With the scene carried over, a later task starts wherever the one before left the objects, and an
    evaluation runs each task at its own seeds: nothing that depends on the layout is judged before those runs
    (the run's own validation judges the goal on the real scene)."""
    import pytest

    from rvlab.tasks.given import check_given_checks
    from rvlab.tasks.taskfile import TaskFile, TaskFileError, TaskSpec

    fine = TaskSpec("fine", "x", checks=[{"check": "in_box", "obj": "cube_blue"}])
    swap = TaskSpec("swap", "x", checks=_swap("cube_red", "cube_green"))
    for order, reset, refused in (([fine, swap], "per_attempt", 1), ([fine, swap], "per_task", 1),
                                  ([swap, fine], "carry_over", 0), ([fine, swap], "carry_over", None),
                                  ([fine, swap], None, None)):
        task_file = TaskFile("t", "", Path("t.toml"), order, label="t.toml")
        if refused is None:
            check_given_checks(task_file, "tabletop", None, reset)
            continue
        with pytest.raises(TaskFileError) as err:
            check_given_checks(task_file, "tabletop", None, reset)
        assert f"tasks[{refused}] (swap)" in str(err.value)


def _proposal(checks: list[dict]) -> cur.TaskProposal:
    return cur.TaskProposal(name="drawn_goal", description="a drawn goal", success_criteria="its checks",
                            checks=[dict(c) for c in checks], difficulty=3)


def _witness_goal(rng: random.Random, scene: str):
    while True:
        draw = draw_goal(rng, blind_share=0.0, scenes=(scene,))
        if draw.witness is not None:
            return draw


def test_the_labs_checks_edit_is_refused_with_the_conflict_and_the_text_kept(tmp_path):
    from test_tui_support import OBS, async_test, fake_factory, wait_for

    from rvlab.config import Settings
    from rvlab.tui.app import LabApp

    @async_test
    async def run() -> None:
        s = Settings()
        s.home, s.llm.backend = str(tmp_path / "home"), "scripted"
        app = LabApp(s, session_factory=fake_factory(), renderer=False)
        async with app.run_test(size=(160, 48)) as pilot:
            await wait_for(pilot, lambda: app.lab.stage == "proposal", what="the proposal")
            app.current_observation = OBS
            await pilot.press("e")
            modal = app.screen
            editor = modal.query_one("#p-checks")
            editor.focus()
            editor.clear()
            typed = "\n".join(json.dumps(c) for c in _swap("cube_red", "cube_green"))
            editor.insert(typed)
            for _ in range(2):  # an objection is accepted on a second save; a proof never is
                await pilot.press("ctrl+s")
                await pilot.pause()
                assert app.screen is modal and editor.text == typed
            shown = str(modal.query_one(".checks-problems").render())
            assert "checks[0]" in shown and "checks[1]" in shown  # both named

    run()
