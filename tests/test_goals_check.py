"""Typed checks (rvlab.goals.check.Check): parsed once where a task enters, the exact dicts at the edges.

Drawn goals (rvlab.goals.generate, every predicate on seeded layouts of every scene) show it for any check, not
for the ladder's: a Check's dict is the normalised check, key order included; it judges and constrains as its
predicate does; a task's prompt text and record are what the dicts were."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from rvlab.agents.curriculum import validate_proposal
from rvlab.agents.proposal import TaskProposal
from rvlab.goals import vocabulary as ck
from rvlab.goals.check import Check, as_check, parse_check, to_dicts
from rvlab.goals.generate import draw_goal
from rvlab.goals.predicates import REGISTRY, evaluate, normalize

QUICK = settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))


@QUICK
@given(st.randoms(use_true_random=False))
def test_a_drawn_goals_checks_parse_to_their_normalised_dicts_and_judge_alike(rng):
    draw = draw_goal(rng)
    names = list(draw.observation["objects"]) + (["box"] if draw.observation.get("box") else [])
    for raw in draw.checks:
        check, problems = parse_check(raw, names)
        assert problems == [] and isinstance(check, Check)
        normalised = normalize(raw, names)[0]
        assert json.dumps(check.to_dict()) == json.dumps(normalised)  # same keys, same order, same values
        assert check.predicate is REGISTRY[normalised["check"]] and check.name == normalised["check"]
        assert check.moved_objects == check.predicate.moved(normalised)
        assert check.constraints(draw.observation, 0) == check.predicate.constraints(normalised, draw.observation, 0)
        assert check.evaluate(draw.observation, draw.observation).to_dict() == \
            evaluate(raw, draw.observation, draw.observation).to_dict()
    task = TaskProposal("drawn_goal", "d", "s", list(draw.checks), 2)
    assert all(isinstance(c, Check) for c in task.checks)
    assert task.to_dict()["checks"] == [normalize(c)[0] for c in draw.checks]
    assert json.loads(task.to_prompt_text().split("Checks: ", 1)[1]) == [normalize(c)[0] for c in draw.checks]


def test_a_check_is_read_only_and_its_dict_is_a_copy():
    check = as_check({"check": "aligned", "objs": ["cube_red", "cube_blue"], "axis": "x"})
    check["objs"].append("cube_green")
    out = check.to_dict()
    out["objs"].append("cube_green")
    assert check["objs"] == ["cube_red", "cube_blue"]
    with pytest.raises(TypeError):
        check["axis"] = "y"  # type: ignore[index]
    assert check == {"check": "aligned", "objs": ["cube_red", "cube_blue"], "axis": "x", "tol": 0.01}


def test_a_bad_check_is_refused_with_its_problem_and_never_typed():
    check, problems = parse_check({"check": "near_xy", "obj": "cube_red"})
    assert check is None and len(problems) == 1 and "'xy'" in problems[0]
    with pytest.raises(ValueError):
        as_check({"check": "nowhere"})
    task = TaskProposal("bad_goal", "d", "s", [{"check": "nowhere"}], 1)
    assert task.checks == [{"check": "nowhere"}] and not isinstance(task.checks[0], Check)


def test_validation_types_a_proposals_checks_against_the_scene_names():
    obs = {"objects": {"cube_red": {"position": [0.5, 0.0, 0.025], "size": [0.05, 0.05, 0.05]},
                       "cube_green": {"position": [0.4, 0.1, 0.025], "size": [0.05, 0.05, 0.05]}},
           "holding": None, "box": None}
    task = TaskProposal("put_red", "d", "s", [{"check": "near_xy", "obj": "red cube", "xy": [0.55, 0.1]}], 1)
    assert validate_proposal(task, obs) == []
    assert isinstance(task.checks[0], Check) and task.checks[0]["obj"] == "cube_red"  # resolved to the scene's name
    typed, problems = ck.validate_checks(to_dicts(task.checks) + [{"check": "in_box"}], ["cube_red", "cube_green"])
    assert [c.to_dict() for c in typed] == to_dicts(task.checks) and len(problems) == 1
