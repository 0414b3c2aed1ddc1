"""A check's target point written in its own numbers is one fact of its predicate (`named_point`), which the
learned-skill cover reads to re-target a skill (agents.skill_cover), instead of `c.get("xy") or c.get("xyz")`."""

from __future__ import annotations

import random
from types import SimpleNamespace

from test_agents_support import scene

from rvlab.agents.decompose import decompose
from rvlab.goals import vocabulary as ck
from rvlab.goals.check import as_check
from rvlab.goals.generate import draw_fixture_goal, draw_goal
from rvlab.goals.predicates import named_point

OBS = scene()  # cube_red [0.45, -0.2], cube_green [0.55, -0.1], cube_blue [0.45, 0.0], cube_yellow [0.6, 0.08], box


def test_at_and_near_xy_name_their_point_and_no_other_predicate_does():
    assert named_point({"check": "at", "obj": "cube_red", "xyz": [0.5, 0.1, 0.025]}) == (0.5, 0.1, 0.025)
    assert as_check({"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1]}).named_point == (0.5, 0.1)
    assert named_point({"check": "near_xy", "obj": "cube_red", "xy": [0.5, "a"]}) is None  # malformed: none
    assert named_point({"check": "no_such_check", "xy": [0.5, 0.1]}) is None
    rng = random.Random(5)
    draws = [draw_goal(rng) for _ in range(40)] + [draw_fixture_goal(rng) for _ in range(5)]
    for c in (c for d in draws for c in d.checks):
        point = named_point(c)
        if c["check"] == "at":
            assert point == tuple(c["xyz"])
        elif c["check"] == "near_xy":
            assert point == tuple(c["xy"])
        else:  # an offset's or a relation's point is computed from the scene: its constraint, not its numbers
            assert point is None, c


def _learned(name, params, task_checks):
    return SimpleNamespace(name=name, kwargs=[SimpleNamespace(name=k, default=v, default_source=None)
                                              for k, v in params.items()],
                           description="", provenance=SimpleNamespace(source="learned",
                                                                      extra={"learned_task": {"checks": task_checks}}))


def _norm(checks):
    out, problems = ck.validate_checks(checks, list(OBS["objects"]) + ["box"])
    assert problems == []
    return out


def test_a_skill_learned_on_an_at_task_is_retargeted_by_its_point():
    """Learned with an `at` (x, y, z), its [x, y, z] default is the learned point, so a new placement re-targets
    it with the new centre; a default that is not that point leaves the step uncovered."""
    at_task = [{"check": "at", "obj": "cube_red", "xyz": [0.5, 0.11, 0.025]}]
    skill = _learned("set_cube_at", {"cube_name": "cube_red", "target": [0.5, 0.11, 0.025]}, at_task)
    d = decompose(_norm([{"check": "near_xy", "obj": "cube_blue", "xy": [0.38, 0.1]}]), OBS, [skill])
    (step,) = d.subgoals
    assert step.covered_by == "set_cube_at"
    assert step.call == f'skills.call("set_cube_at", cube_name="cube_blue", target={list(step.target)})'.replace(
        "'", '"')
    stale = _learned("set_cube_at", {"cube_name": "cube_red", "target": [0.3, 0.3, 0.025]}, at_task)
    again = decompose(_norm([{"check": "near_xy", "obj": "cube_blue", "xy": [0.38, 0.1]}]), OBS, [stale])
    assert again.subgoals[0].covered_by == "pick_and_place_cube"


def test_a_sequence_skill_learned_on_at_checks_does_a_new_row_in_one_call():
    task = [{"check": "at", "obj": o, "xyz": xyz} for o, xyz in
            (("cube_red", [0.35, 0.11, 0.025]), ("cube_green", [0.43, 0.11, 0.025]))]
    row = _learned("place_all", {"cube_names": ["cube_red", "cube_green"],
                                 "targets": [[0.35, 0.11, 0.025], [0.43, 0.11, 0.025]]}, task)
    d = decompose(_norm([{"check": "near_xy", "obj": "cube_blue", "xy": [0.53, -0.3]},
                         {"check": "near_xy", "obj": "cube_yellow", "xy": [0.63, -0.3]}]), OBS, [row])
    assert d.whole_by == "place_all"
    assert d.whole_call.startswith('skills.call("place_all", cube_names=["cube_blue", "cube_yellow"], targets=[[0.53, ')
