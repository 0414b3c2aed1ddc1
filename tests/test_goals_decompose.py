"""The goal solver under the decomposition, only where the rules gave no sub-goal at all: every recorded task
(the ladder's rungs on the scenes' layouts, every task of the three suites) decomposes exactly as before, so
the recorded sessions' prompts are unchanged (the replay tests replay them byte for byte), while the issue's
probes, which got no sub-goal, now get the solver's, and they meet their checks."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from rvlab.agents import checks as ck
from rvlab.agents.decompose import decompose
from rvlab.agents.ladder import LADDER
from rvlab.goals.observe import seeded_observation
from rvlab.tasks import given
from rvlab.tasks.taskfile import load_task_file

REPO = Path(__file__).resolve().parents[1]
SUITES = [(path.stem, task) for path in sorted((REPO / "scenes" / "suites").glob("*.toml"))
          for task in load_task_file(path).tasks]
LAYOUTS = [(scene, seed) for scene in ("tabletop", "six_cubes", "cubes_and_cylinders") for seed in (None, 1, 2, 3)]


def _same(checks, obs) -> None:
    before, after = decompose(checks, obs, solver_fallback=False), decompose(checks, obs)
    assert after.to_dict() == before.to_dict() and after.prompt_text() == before.prompt_text()


@pytest.mark.parametrize("suite,task", SUITES, ids=[f"{s}:{t.name}" for s, t in SUITES])
def test_suite_tasks_decompose_as_before(suite, task):
    obs = seeded_observation(task.scene or "tabletop", task.seed)
    _same(given.prepare(task, obs, source="suite").proposal.checks, obs)


@pytest.mark.parametrize("scene,seed", LAYOUTS)
def test_ladder_rungs_decompose_as_before(scene, seed):
    obs = seeded_observation(scene, seed)
    for name, build in LADDER:
        proposal = build(obs, None, name)
        if proposal is not None:
            _same(proposal["checks"] if isinstance(proposal, dict) else proposal.checks, obs)


def _predicted(obs, decomposition):
    post = copy.deepcopy(obs)
    for step in decomposition.subgoals:
        post["objects"][step.obj]["position"] = list(step.target)
        post["objects"][step.obj]["yaw"] = 0.0
    return post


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
    assert decompose(checks, obs, solver_fallback=False).subgoals == []  # the rules alone: none
    decomposition = decompose(checks, obs)
    assert decomposition.subgoals and decomposition.notes == []
    assert all(s.call.startswith('skills.call("pick_and_place_cube"') for s in decomposition.subgoals)
    results = ck.evaluate_all(checks, obs, _predicted(obs, decomposition))
    assert all(r.passed for r in results), ck.format_results(results)
