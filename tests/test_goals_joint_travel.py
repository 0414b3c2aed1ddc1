"""A joint check's `travel` (how far the hand carries a drawer or lid from where it is, which the planner's
prompt gives the model as a parameter) is right for any goal and any start: over generated fixture goals with
every joint started anywhere in its travel, a check that fails at the start passes once its joint has been
carried that far (a lid carried past closed stops on the walls), and `travel` is None only where the check
passes already. The decomposition turns each such check into one joint move with that travel."""

from __future__ import annotations

import copy
import random

from hypothesis import given, settings, strategies as st

import rvlab.goals  # noqa: F401  registers every predicate
from rvlab.agents.decompose import decompose
from rvlab.goals.generate import draw_fixture_goal
from rvlab.goals.predicates import REGISTRY, evaluate


def _with_joint(obs: dict, name: str, q: float) -> dict:
    out = copy.deepcopy(obs)
    f = out["articulated"][name]
    lo, hi = (float(v) for v in f["limits"])
    f["joint_position"] = min(hi, max(lo, q))
    f["open_fraction"] = (f["joint_position"] - lo) / (hi - lo)
    return out


def _started_anywhere(seed: int, fractions: list[float]) -> tuple[dict, list[dict]]:
    draw = draw_fixture_goal(random.Random(seed))
    obs = draw.observation
    for name, frac in zip(sorted(obs["articulated"]), fractions):
        lo, hi = (float(v) for v in obs["articulated"][name]["limits"])
        obs = _with_joint(obs, name, lo + frac * (hi - lo))
    joints = [c for c in draw.checks if hasattr(REGISTRY[c["check"]], "travel")]
    return obs, joints


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.lists(st.sampled_from([0.0, 0.03, 0.3, 0.7, 1.0]), min_size=4, max_size=4))
def test_a_joint_carried_by_its_travel_meets_its_check(seed, fractions):
    obs, joints = _started_anywhere(seed, fractions)
    for check in joints:
        pred = REGISTRY[check["check"]]
        travel = pred.travel(check, obs)  # the draws are validated, so every default is filled in
        passes = evaluate(check, obs, obs).passed
        assert (travel is None) == passes, (check, travel)
        if travel is not None:
            name = check["obj"]
            post = _with_joint(obs, name, float(obs["articulated"][name]["joint_position"]) + travel)
            assert evaluate(check, obs, post).passed, (check, travel, post["articulated"][name])


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.lists(st.sampled_from([0.0, 0.5, 1.0]), min_size=4, max_size=4))
def test_the_decomposition_has_one_joint_move_per_joint_check_that_fails_at_the_start(seed, fractions):
    obs, joints = _started_anywhere(seed, fractions)
    failing = [c for c in joints if not evaluate(c, obs, obs).passed]
    d = decompose(joints, obs)
    assert [j.fixture for j in d.joints] == [c["obj"] for c in failing]
    assert all(j.kind == obs["articulated"][j.fixture]["kind"] for j in d.joints)
    if len(failing) == 1 and not d.subgoals:  # the prompt's parameters line: that fixture and its travel
        assert d.parameter_names() == ["fixture", "travel"] and f'"{failing[0]["obj"]}"' in d.parameters()
