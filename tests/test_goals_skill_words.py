"""Each predicate class owns its words for a stored skill's name and description and the planner's example that
fits it; `agents.naming` and `agents.planner` read them through the registry and keep no table of their own.
(That the words and choices are those of before is tests/test_goal_words_recorded.py.)"""

from __future__ import annotations

from rvlab.agents import naming
from rvlab.agents.planner import EXAMPLE_PRECEDENCE, EXAMPLES, choose_example
from rvlab.agents.proposal import TaskProposal
from rvlab.goals.args import Arg
from rvlab.goals.predicates import REGISTRY, GoalPredicate, SkillWords, fitting_examples, skill_words

SHAPES = {"cube_red": "box", "cube_green": "box"}


class _Probe(GoalPredicate):
    """A predicate no module knows by name: what naming and the planner do with it comes from its class alone."""
    name, doc, moves = "probe_push", "a test's predicate", ("obj",)
    args = (Arg("obj", "object"),)
    naming = SkillWords("push", "push an object along the table", -1)
    example = "lift"


def _task(checks):
    return TaskProposal(name="t", description="", success_criteria="", checks=checks, difficulty=1)


def test_ranks_are_distinct_and_examples_exist():
    words = [p.naming for p in REGISTRY.values() if p.naming is not None]
    assert len({w.rank for w in words}) == len(words)  # the order of a description's phrases is never a tie
    named = {p.example for p in REGISTRY.values()} | {p.row_example for p in REGISTRY.values()}
    assert named - {""} <= set(EXAMPLES)
    assert set(EXAMPLE_PRECEDENCE) <= set(EXAMPLES)


def test_a_registered_class_gives_the_name_description_and_example(monkeypatch):
    monkeypatch.setitem(REGISTRY, _Probe.name, _Probe())
    kinds = ["near_xy", "probe_push"]
    assert [w.verb for w in skill_words(kinds)] == ["push", "place"]  # its rank (-1) comes first
    assert naming.derived_name(kinds, ["cube_red"], SHAPES) == "push_cube"
    assert naming.derived_description(kinds, ["obj"]) == (
        "Push an object along the table; set objects down at target x, y positions on the table. "
        "Objects and targets are keyword parameters: obj.")
    probe = {"check": "probe_push", "obj": "cube_red"}
    near = {"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01}
    assert fitting_examples([near, probe], several=False) == ["place", "lift"]
    assert choose_example(_task([near, probe])) == "lift"  # lift comes before place in the precedence


def test_words_follow_the_class_not_a_table(monkeypatch):
    """Changing a class's words changes the derived name: nothing else holds them."""
    on_top = type(REGISTRY["on_top"])
    assert naming.derived_name(["on_top"], ["cube_red"], SHAPES) == "stack_cube"
    monkeypatch.setattr(on_top, "naming", SkillWords("perch", "perch one object on another", 1))
    assert naming.derived_name(["on_top"], ["cube_red"], SHAPES) == "perch_cube"
    monkeypatch.setattr(on_top, "naming", None)
    assert naming.derived_name(["on_top"], ["cube_red"], SHAPES) == "move_cube"


def test_row_example_needs_two_movers_and_unknown_checks_fit_none():
    row = {"check": "aligned", "objs": ["cube_red", "cube_green"], "axis": "x", "tol": 0.01}
    assert fitting_examples([row], several=True) == ["line"]
    assert fitting_examples([row], several=False) == [""]
    assert fitting_examples([{"check": "no_such_check"}], several=True) == [""]
    assert skill_words(["no_such_check", "unchanged"]) == []
    assert naming.derived_name(["no_such_check"], ["cube_red"], SHAPES) == "move_cube"
