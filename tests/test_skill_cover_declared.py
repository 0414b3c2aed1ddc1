"""A learned skill covers a sub-goal by what its learned task's checks declare (each constraint's `one_move`,
read through the registry), not by a table of predicate names: a predicate registered here, unknown to
rvlab.agents.skill_cover, is covered when its constraint is a placement and not when it is none."""

from __future__ import annotations

from typing import Any, Iterator

import pytest
from test_agents_support import scene
from test_skill_cover_recorded import learned

from rvlab.agents.decompose import decompose
from rvlab.goals import vocabulary as ck
from rvlab.goals.args import Arg, tol_arg
from rvlab.goals.check import as_check
from rvlab.goals.constraints import Constraint, FixedPoint, Inside, OneMove, Raised
from rvlab.goals.predicates import REGISTRY, GoalPredicate, register

OBS = scene()  # cube_red [0.45, -0.2], cube_green [0.55, -0.1], cube_blue [0.45, 0.0], cube_yellow [0.6, 0.08], box


def _never(a: dict[str, Any], pre: Any, post: Any) -> tuple[bool, str, dict[str, Any]]:
    return False, "not measured here", {}


class AtMark(GoalPredicate):
    """A centre at a mark the check writes: a fixed point by another name and argument."""
    name, doc, moves = "at_mark_test", "centre at a mark", ("obj",)
    args = (Arg("obj", "object"), Arg("mark", "xy"), tol_arg())
    measure = staticmethod(_never)

    def named_point(self, a: Any) -> tuple[float, ...] | None:
        return tuple(float(v) for v in a["mark"])

    def constraints(self, a: Any, obs: Any, source: int) -> list[Constraint]:
        return [FixedPoint(source, a["obj"], a["mark"][0], a["mark"][1], None, a["tol"])]


class InBin(GoalPredicate):
    """Inside the scene's container, said another way."""
    name, doc, moves = "in_bin_test", "inside the bin", ("obj",)
    args = (Arg("obj", "object"), tol_arg())
    measure = staticmethod(_never)

    def constraints(self, a: Any, obs: Any, source: int) -> list[Constraint]:
        return [Inside(source, a["obj"], "box", a["tol"])]


class RaisedBy(GoalPredicate):
    """Up by a height: no placement (nothing it can rest on holds it there)."""
    name, doc, moves = "raised_test", "centre up by dz", ("obj",)
    args = (Arg("obj", "object"), Arg("dz", "number", low=0, high=0.5))
    measure = staticmethod(_never)

    def constraints(self, a: Any, obs: Any, source: int) -> list[Constraint]:
        return [Raised(source, a["obj"], a["dz"])]


@pytest.fixture
def registered() -> Iterator[None]:
    """The three test predicates in the registry for one test, and gone after it (every prompt stays as it is)."""
    for cls in (AtMark, InBin, RaisedBy):
        register(cls)
    try:
        yield
    finally:
        for cls in (AtMark, InBin, RaisedBy):
            REGISTRY.pop(cls.name, None)


def _norm(checks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out, problems = ck.validate_checks(checks, list(OBS["objects"]) + ["box"])
    assert problems == []
    return out


def test_the_declared_move_of_a_new_predicates_check_is_its_constraints(registered):
    assert as_check({"check": "at_mark_test", "obj": "cube_red", "mark": [0.5, 0.1]}).one_move == \
        OneMove("place", point=True)
    assert as_check({"check": "in_bin_test", "obj": "cube_red"}).one_move == OneMove("in_box", shared=True)
    assert as_check({"check": "raised_test", "obj": "cube_red", "dz": 0.1}).one_move is None


def test_a_skill_learned_on_a_new_placement_predicate_covers_a_place_and_is_retargeted(registered):
    mark = learned("set_at_mark", {"cube_name": "cube_red", "spot": [0.5, 0.11]},
                   [{"check": "at_mark_test", "obj": "cube_red", "mark": [0.5, 0.11]}])
    d = decompose(_norm([{"check": "near_xy", "obj": "cube_blue", "xy": [0.38, 0.1]}]), OBS, [mark])
    (step,) = d.subgoals
    assert step.covered_by == "set_at_mark"
    assert step.call == f'skills.call("set_at_mark", cube_name="cube_blue", spot={list(step.target[:2])})'.replace(
        "'", '"')
    untargeted = learned("set_at_mark", {"cube_name": "cube_red"},
                         [{"check": "at_mark_test", "obj": "cube_red", "mark": [0.5, 0.11]}])
    again = decompose(_norm([{"check": "near_xy", "obj": "cube_blue", "xy": [0.38, 0.1]}]), OBS, [untargeted])
    assert again.subgoals[0].covered_by == "pick_and_place_cube"  # it would set the cube at the learned mark


def test_a_new_container_predicate_covers_a_lone_box_move_and_a_non_placement_covers_nothing(registered):
    binned = learned("drop_in_bin", {"cube_name": "cube_red"}, [{"check": "in_bin_test", "obj": "cube_red"}])
    raised = learned("raise_cube", {"cube_name": "cube_red"}, [{"check": "raised_test", "obj": "cube_red", "dz": 0.1}])
    one = decompose(_norm([{"check": "in_box", "obj": "cube_blue"}]), OBS, [raised, binned])
    assert [s.covered_by for s in one.subgoals] == ["drop_in_bin"]
    assert one.subgoals[0].call == 'skills.call("drop_in_bin", cube_name="cube_blue")'
    two = decompose(_norm([{"check": "in_box", "obj": "cube_green"}, {"check": "in_box", "obj": "cube_blue"}]), OBS,
                    [raised, binned])
    assert [s.covered_by for s in two.subgoals] == ["pick_and_place_cube"] * 2  # both at one spot otherwise
    place = decompose(_norm([{"check": "near_xy", "obj": "cube_blue", "xy": [0.38, 0.1]}]), OBS, [raised, binned])
    assert [s.covered_by for s in place.subgoals] == ["pick_and_place_cube"]


def test_a_stack_skill_learned_on_a_support_written_as_a_list_of_one_is_retargeted_to_the_new_support():
    """`b` written as a list of one support is that support (its `RestsOn` has one): the skill's support default
    is re-targeted (the table of names read only a string `b`, and kept the learned support)."""
    listed = learned("stack_on_listed", {"top": "cube_red", "bottom": "cube_green"},
                     [{"check": "on_top", "a": "cube_red", "b": ["cube_green"]}])
    d = decompose(_norm([{"check": "on_top", "a": "cube_blue", "b": "cube_yellow"}]), OBS, [listed])
    assert d.subgoals[-1].covered_by == "stack_on_listed"
    assert d.subgoals[-1].call == 'skills.call("stack_on_listed", top="cube_blue", bottom="cube_yellow")'


def test_a_stack_skill_covers_only_a_support_it_can_be_told_or_was_learned_on():
    """A skill learned resting across two supports covers no sub-goal (a sub-goal's call names one support);
    one with no support parameter covers a stack onto the support it was learned on, not onto another (its
    call could not say the new one: the object would go onto the old)."""
    across = learned("stack_across", {"top": "cube_red", "bottoms": ["cube_green", "cube_blue"]},
                     [{"check": "on_top", "a": "cube_red", "b": ["cube_green", "cube_blue"]}])
    fixed = learned("stack_on_green", {"top": "cube_red"}, [{"check": "on_top", "a": "cube_red", "b": "cube_green"}])
    onto_yellow = decompose(_norm([{"check": "on_top", "a": "cube_blue", "b": "cube_yellow"}]), OBS, [across, fixed])
    assert [s.covered_by for s in onto_yellow.subgoals] == ["pick_and_place_cube"]
    onto_green = decompose(_norm([{"check": "on_top", "a": "cube_blue", "b": "cube_green"}]), OBS, [across, fixed])
    assert [s.covered_by for s in onto_green.subgoals] == ["stack_on_green"]
    assert onto_green.subgoals[0].call == 'skills.call("stack_on_green", top="cube_blue")'
