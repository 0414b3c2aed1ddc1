"""The decomposition is the goal solver's result, worded: on every recorded task (the ladder's rungs on the
scenes' layouts, every task of the three suites) the sub-goals are the solver's moves, in its order, with its
targets, and they meet the task's checks when the moved objects stand at them; what the solver leaves to the
skill has no sub-goal and a note per check left. The issue's probes, which the old special-case rules gave no
sub-goal, get sub-goals that meet their checks."""

from __future__ import annotations

import copy

import pytest
from goals_support import SCENES, ladder_goals, suite_goal, suite_tasks
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rvlab.agents.decompose import decompose
from rvlab.agents.joint_moves import accounted_for
from rvlab.agents.ladder_fixtures import too_wide
from rvlab.goals import vocabulary as ck
from rvlab.goals.generate import draw_goal
from rvlab.goals.observe import seeded_observation
from rvlab.goals.solver import solve

SUITES = suite_tasks()
LAYOUTS = [(scene, seed) for scene in SCENES for seed in (None, 1, 2, 3)]
ACTION = {"place": "place", "stack_on": "stack_on", "in_box": "in_box", "park": "out_of_the_way"}


def _predicted(obs, decomposition, pushed=()):
    post = copy.deepcopy(obs)
    for obj, target in [(s.obj, s.target) for s in decomposition.subgoals] + [(m.obj, m.target) for m in pushed]:
        post["objects"][obj]["position"] = list(target)
        post["objects"][obj]["yaw"] = 0.0
    return post


def _is_the_solution(checks, obs) -> None:
    """The sub-goals are the solver's moves, but for an object too wide for the open fingers: that move is a
    push (no pick-and-place moves it), one per such move, and the prompt shows it even with no sub-goal."""
    d, solution = decompose(checks, obs), solve(checks, obs)
    pushed = [m for m in solution.moves if too_wide(obs["objects"][m.obj])]
    assert [(s.obj, s.action, s.target) for s in d.subgoals] == \
        [(m.obj, ACTION[m.kind], m.target) for m in solution.moves if m not in pushed]
    assert [(p.obj, p.target_xy) for p in d.pushes] == [(m.obj, list(m.target)[:2]) for m in pushed]
    assert all(p.text in d.prompt_text() for p in d.pushes)
    if solution.status == "solved":
        assert d.notes == []
        assert all(r.passed for r in ck.evaluate_all(checks, obs, _predicted(obs, d, pushed)))
    elif solution.status == "unsatisfiable":  # one note, naming every check in conflict
        assert d.subgoals == [] and d.prompt_text() == "" and len(d.notes) == 1 and d.pushes == []
        assert all(f"{checks[k]['check']}(" in d.notes[0] for k in solution.conflicts)
    elif solution.status == "partial":  # the placement part as sub-goals, one note per check left to the skill
        # but for those the placements and the joint moves make whole (a joint, an inside once its object is in)
        whole = accounted_for(checks, {m.obj for m in solution.moves if m not in pushed})
        assert len(d.notes) >= len([k for k in solution.left if k not in whole])
        assert all(k not in s.checks for s in d.subgoals for k in solution.left)
        skill = set(solution.left)
        assert all(r.passed for k, r in enumerate(ck.evaluate_all(checks, obs, solution.predicted)) if k not in skill)
    else:
        whole = accounted_for(checks, set()) if not ck.moved_objects(checks) else set()
        assert d.subgoals == [] and len(d.notes) == len([k for k in solution.left if k not in whole])
        assert (d.prompt_text() == "") == (not pushed)


@pytest.mark.parametrize("suite,task", SUITES, ids=[f"{s}:{t.name}" for s, t in SUITES])
def test_suite_tasks_decompose_into_the_solvers_moves(suite, task):
    _is_the_solution(*suite_goal(task))


@pytest.mark.parametrize("scene,seed", LAYOUTS)
def test_ladder_rungs_decompose_into_the_solvers_moves(scene, seed):
    goals, obs = ladder_goals(scene, seed)
    for checks in goals:
        _is_the_solution(checks, obs)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.randoms(use_true_random=False))
def test_drawn_goals_decompose_into_the_solvers_moves(rng):
    """Generated goals on every scene (witness and blind draws): the same holds for goals no one wrote."""
    draw = draw_goal(rng)
    _is_the_solution(draw.checks, draw.observation)


@pytest.mark.parametrize("probe", ["beside_without_aligned", "order_of_three"])
def test_the_probes_get_sub_goals_that_meet_their_checks(probe):
    obs = seeded_observation("tabletop", 11)
    if probe == "beside_without_aligned":
        raw = [{"check": "spacing", "objs": ["cube_green", "cube_red"], "d": 0.09, "axis": "x"},
               {"check": "order", "objs": ["cube_green", "cube_red"], "axis": "x"},
               {"check": "unchanged", "objs": ["cube_green"]}]
    else:
        names = sorted(["cube_red", "cube_green", "cube_blue"], key=lambda n: -obs["objects"][n]["position"][1])
        raw = [{"check": "order", "objs": names, "axis": "y", "min_gap": 0.05}]
    checks, problems = ck.validate_checks(raw, list(obs["objects"]) + ["box"])
    assert problems == []
    decomposition = decompose(checks, obs)
    assert decomposition.subgoals and decomposition.notes == []
    assert all(s.call.startswith('skills.call("pick_and_place_cube"') for s in decomposition.subgoals)
    results = ck.evaluate_all(checks, obs, _predicted(obs, decomposition))
    assert all(r.passed for r in results), ck.format_results(results)
