"""The solver on the tasks people wrote (the three held-out suites) and on the ladder (every rung, every scene,
three layouts each), none of which it has a rule for: each is solved, with its checks passing and no bodies
intersecting or floating on the predicted state, except a lift higher than anything can carry the object,
which is left to the skill (it must hold the object up), and a task with a joint, an inside or a yaw (the
workshop suite), whose checks of those kinds alone the solver leaves to the skill. Read-only: nothing here feeds
back into the solver; a failure found here is reproduced by the generator first (tests/test_goals_solver.py)."""

from __future__ import annotations

import pytest
from goals_support import SCENES, ladder_goals, suite_goal, suite_tasks

from rvlab.goals.plausible import collisions, unsupported
from rvlab.goals.predicates import REGISTRY, evaluate
from rvlab.goals.predicates_articulated import VOCABULARY as ARTICULATED
from rvlab.goals.solver import solve

SUITES = suite_tasks()
LAYOUTS = [(scene, seed) for scene in SCENES for seed in (None, 1, 2)]


def _judge(checks, obs) -> None:
    solution = solve(checks, obs)
    if solution.status == "left_to_skill":
        kinds = {c["check"] for c in checks if c["check"] != "unchanged"}
        articulated = {k for k in kinds if REGISTRY[k].vocabulary == ARTICULATED}
        if articulated:  # a joint, an inside or a yaw (the workshop suite): no pick-and-place does it; every
            left = {checks[i]["check"] for i in solution.to_dict()["left"]}  # such check is named, and any other
            assert articulated <= left, solution.to_dict()  # left is the placement part's own: alone, it is left too
            if left - articulated:
                base = [c for c in checks if REGISTRY[c["check"]].vocabulary != ARTICULATED]
                assert solve(base, obs).status == "left_to_skill", solution.to_dict()
            return
        assert kinds == {"lifted"}, solution.to_dict()
        return
    assert solution.status in ("solved", "partial"), solution.to_dict()
    skill = set(solution.left)  # partial: the placement part planned, a joint, an inside's state or a yaw left
    assert skill <= {k for k, c in enumerate(checks) if REGISTRY[c["check"]].vocabulary == ARTICULATED}
    failed = [r.detail for k, r in ((k, evaluate(c, obs, solution.predicted)) for k, c in enumerate(checks))
              if not r.passed and k not in skill]
    assert failed == [] and collisions(solution.predicted) == [] and unsupported(solution.predicted) == []


@pytest.mark.parametrize("suite,task", SUITES, ids=[f"{s}:{t.name}" for s, t in SUITES])
def test_every_suite_task_is_solved_or_a_lift_left_to_the_skill(suite, task):
    _judge(*suite_goal(task))


@pytest.mark.parametrize("scene,seed", LAYOUTS)
def test_every_ladder_rung_is_solved(scene, seed):
    goals, obs = ladder_goals(scene, seed)
    for checks in goals:
        _judge(checks, obs)
    assert len(goals) >= 7
