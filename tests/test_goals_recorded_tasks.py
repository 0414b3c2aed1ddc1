"""The solver on the tasks people wrote (the three held-out suites) and on the ladder (every rung, every scene,
three layouts each), none of which it has a rule for: each is solved, with its checks passing and no bodies
intersecting or floating on the predicted state, except a lift higher than anything can carry the object,
which is left to the skill (it must hold the object up). Read-only: nothing here feeds back into the solver;
a failure found here is reproduced by the generator first (tests/test_goals_solver.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rvlab.agents.ladder import LADDER
from rvlab.goals.observe import seeded_observation
from rvlab.goals.plausible import collisions, unsupported
from rvlab.goals.predicates import evaluate
from rvlab.goals.solver import solve
from rvlab.tasks import given
from rvlab.tasks.taskfile import load_task_file

REPO = Path(__file__).resolve().parents[1]
SUITES = [(path.stem, task) for path in sorted((REPO / "scenes" / "suites").glob("*.toml"))
          for task in load_task_file(path).tasks]
LAYOUTS = [(scene, seed) for scene in ("tabletop", "six_cubes", "cubes_and_cylinders") for seed in (None, 1, 2)]


def _judge(checks, obs) -> None:
    solution = solve(checks, obs)
    if solution.status == "left_to_skill":
        assert {c["check"] for c in checks if c["check"] != "unchanged"} == {"lifted"}, solution.to_dict()
        return
    assert solution.status == "solved", solution.to_dict()
    failed = [r.detail for r in (evaluate(c, obs, solution.predicted) for c in checks) if not r.passed]
    assert failed == [] and collisions(solution.predicted) == [] and unsupported(solution.predicted) == []


@pytest.mark.parametrize("suite,task", SUITES, ids=[f"{s}:{t.name}" for s, t in SUITES])
def test_every_suite_task_is_solved_or_a_lift_left_to_the_skill(suite, task):
    obs = seeded_observation(task.scene or "tabletop", task.seed)
    _judge(given.prepare(task, obs, source="suite").proposal.checks, obs)


@pytest.mark.parametrize("scene,seed", LAYOUTS)
def test_every_ladder_rung_is_solved(scene, seed):
    obs = seeded_observation(scene, seed)
    built = 0
    for name, build in LADDER:
        proposal = build(obs, None, name)
        if proposal is not None:
            _judge(proposal["checks"] if isinstance(proposal, dict) else proposal.checks, obs)
            built += 1
    assert built >= 7
