"""A composite learned on a task of one kind does a later task of that kind whole (issues 30 and 31): over
generated fixture goals with one placement and joint moves, pushes or turns, a skill verified on the same goal
for another object of that size, set at the same place, covers the task in one call that names this task's
object, its joint moves included (`whole_moves`, which direct reuse runs with no model call); a skill verified
on less than the task asks, or on more, or at another place, does not. Each push and turn calls a learned push
or turn, and direct reuse makes every move in order."""

from __future__ import annotations

import json
import random

from hypothesis import given, settings, strategies as st

from rvlab.agents.decompose import decompose
from rvlab.agents.ladder_fixtures import too_wide
from rvlab.agents.skill_cover import _swapped
from rvlab.agents.subgoals import rounded
import rvlab.goals  # noqa: F401  registers every predicate
from rvlab.goals.generate import draw_fixture_goal
from rvlab.goals.predicates import REGISTRY, evaluate
from rvlab.goals.solver import Goal, solve
from rvlab.goals.vocabulary import moved_objects
from rvlab.agents.covering import covering_calls


class _Learned:
    """A library record as the decomposition reads it: run()'s keywords and the task it was verified on."""
    def __init__(self, name, params, checks):
        self.name, self.kwargs, self.description = name, params, ""
        self.provenance = type("P", (), {"extra": {"learned_task": {"checks": checks}}})()


def _case(seed):
    """A generated fixture goal whose decomposition is one placement plus moves no pick-and-place makes, an
    object of the placed one's size to exchange it with, and the composite learned on the exchanged task."""
    rng = random.Random(seed)
    while True:
        draw = draw_fixture_goal(rng)
        obs, checks = draw.observation, draw.checks
        d = decompose(checks, obs)
        if len(d.subgoals) != 1 or d.notes or not (d.joints or d.pushes or d.turns):
            continue
        placed = d.subgoals[0]
        if placed.obj not in moved_objects(checks):
            continue  # set aside for another object's sake: no check of the task names it as moved
        objects = obs["objects"]
        twins = [n for n, o in objects.items() if n != placed.obj and o["shape"] == objects[placed.obj]["shape"]
                 and o["size"] == objects[placed.obj]["size"]]
        if not twins:
            continue
        twin = rng.choice(twins)
        learned_checks = _swapped(checks, placed.obj, twin)  # verified setting the twin where this task sets its object
        skill = _Learned("put_it_away", {"cube_name": twin, "target_xy": [rounded(v) for v in placed.target[:2]]},
                         learned_checks)
        return obs, checks, placed, twin, skill


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_a_composite_of_this_kind_covers_the_whole_task_with_this_tasks_object(seed):
    obs, checks, placed, _, skill = _case(seed)
    d = decompose(checks, obs, [skill])
    xy = json.dumps([rounded(v) for v in placed.target[:2]])
    assert d.whole_moves and d.whole_by == "put_it_away"
    assert d.whole_call == f'skills.call("put_it_away", cube_name="{placed.obj}", target_xy={xy})'
    calls = covering_calls(d)
    assert calls is not None and [c.skill for c in calls] == ["put_it_away"]  # one call, joint moves included


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_a_composite_verified_on_less_or_more_than_the_task_asks_covers_nothing(seed):
    obs, checks, placed, twin, skill = _case(seed)
    learned_checks = skill.provenance.extra["learned_task"]["checks"]
    failing = [k for k, c in enumerate(checks) if not evaluate(c, obs, obs).passed and c["check"] != "unchanged"]
    dropped = [c for k, c in enumerate(learned_checks) if k != failing[-1]]
    less = _Learned("put_it_away", dict(skill.kwargs), dropped)
    more = _Learned("put_it_away", dict(skill.kwargs),
                    learned_checks + [{"check": "turned_by", "obj": twin, "angle": 1.0, "tol": 0.1}])
    elsewhere = _Learned("put_it_away", dict(skill.kwargs, target_xy=[placed.target[0] + 0.05, placed.target[1]]),
                         learned_checks)
    for other in (less, more, elsewhere):
        d = decompose(checks, obs, [other])
        assert not d.whole_moves and not (d.whole_call and d.whole_by == "put_it_away" and d.joints)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2))
def test_a_default_where_the_learned_task_placed_its_object_is_re_targeted_to_this_tasks_spot(seed, dx, dy):
    """A composite learned on another layout keeps that layout's spot as its default (inside a drawer that stands
    elsewhere now); the store keeps where the solver placed the object (`learned_moves.placed`), so that default
    is the placement's target and this task's call re-targets it. Without the record it is a position the task
    does not say, and the composite covers nothing."""
    obs, checks, placed, twin, skill = _case(seed)
    there = [rounded(placed.target[0] + dx), rounded(placed.target[1] + dy)]
    if abs(there[0] - rounded(placed.target[0])) < 2e-3 and abs(there[1] - rounded(placed.target[1])) < 2e-3:
        return  # the same spot: covered by the rule before
    learned_checks = skill.provenance.extra["learned_task"]["checks"]
    unrecorded = _Learned("put_it_away", dict(skill.kwargs, target_xy=there), learned_checks)
    assert not decompose(checks, obs, [unrecorded]).whole_moves
    recorded = _Learned("put_it_away", dict(skill.kwargs, target_xy=there), learned_checks)
    recorded.provenance.extra["learned_moves"] = {"placed": {twin: [*there, placed.target[2]]}}
    d = decompose(checks, obs, [recorded])
    xy = json.dumps([rounded(v) for v in placed.target[:2]])
    assert d.whole_moves and d.whole_call == f'skills.call("put_it_away", cube_name="{placed.obj}", target_xy={xy})'
    elsewhere = _Learned("put_it_away", dict(skill.kwargs, target_xy=there), learned_checks)
    elsewhere.provenance.extra["learned_moves"] = {"placed": {placed.obj: [*there, placed.target[2]]}}
    if placed.obj != twin:  # the spot recorded for another object than the one its default names
        assert not decompose(checks, obs, [elsewhere]).whole_moves


class _Pushed(_Learned):
    """A record whose task pushed an object (loop.storing's `learned_moves.pushed`)."""
    def __init__(self, name, params, checks, pushed):
        super().__init__(name, params, checks)
        self.provenance.extra["learned_moves"] = {"pushed": pushed}


def _with(kind, seed):
    rng = random.Random(seed)
    while True:
        draw = draw_fixture_goal(rng)
        d = decompose(draw.checks, draw.observation)
        if getattr(d, kind):
            return draw, d


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_each_push_calls_a_learned_push_with_the_solvers_target_and_no_other_skill(seed):
    draw, d = _with("pushes", seed)
    push = _Pushed("shove", {"obj": "other_block", "target_xy": [0.4, 0.1]},
                   [{"check": "near_xy", "obj": "other_block", "xy": [0.4, 0.1]}], ["other_block"])
    placer = _Learned("set_it", {"obj": "other_block", "target_xy": [0.4, 0.1]},
                      [{"check": "near_xy", "obj": "other_block", "xy": [0.4, 0.1]}])  # learned by a pick-and-place
    with_push = decompose(draw.checks, draw.observation, [placer, push])
    assert [p.call for p in with_push.pushes] == [
        f'skills.call("shove", obj="{p.obj}", target_xy={json.dumps(p.target_xy)})' for p in d.pushes]
    assert all(not p.call for p in decompose(draw.checks, draw.observation, [placer]).pushes)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_each_turn_calls_a_learned_turn_with_the_angle_from_its_yaw_now(seed):
    draw, d = _with("turns", seed)
    turn = _Learned("spin", {"cube_name": "cube_x", "angle": 0.5},
                    [{"check": "turned_by", "obj": "cube_x", "angle": 0.5}])
    other = _Learned("spin_not", {"cube_name": "cube_x", "angle": 0.5}, [{"check": "near_xy", "obj": "cube_x", "xy": [0.4, 0.1]}])
    turned = decompose(draw.checks, draw.observation, [other, turn])
    assert [t.call for t in turned.turns] == [f'skills.call("spin", cube_name="{t.obj}", angle={t.angle:g})'
                                              if not too_wide(draw.observation["objects"][t.obj]) else "" for t in d.turns]
    assert all(not t.call for t in decompose(draw.checks, draw.observation, [other]).turns)


def test_direct_reuse_makes_every_move_in_order_and_none_when_one_has_no_learned_skill():
    from rvlab.agents.subgoals import Decomposition, JointMove, PushMove, SubGoal, TurnMove
    call = lambda name: f'skills.call("{name}", x=1)'  # noqa: E731
    d = Decomposition(subgoals=[SubGoal(1, "cube_red", "place", [0.5, 0.0, 0.025], None, "", "put", call("put"), [], "")],
                      joints=[JointMove("drawer", "drawer", 0.1, "", "before", call("open")),
                              JointMove("drawer", "drawer", -0.1, "", "after", call("shut"))],
                      pushes=[PushMove("block", [0.4, 0.1], call("shove"))], turns=[TurnMove("cube_red", 1.0, call("spin"))])
    assert [c.skill for c in covering_calls(d)] == ["open", "shove", "put", "spin", "shut"]
    d.turns[0].call = ""
    assert covering_calls(d) is None


def _yaw_checked(checks, obs, d):
    """Each yaw check's index -> whether a turn where its object stands makes it: no move of the solver's takes
    the object (placed, parked or pushed) and the fingers can grasp it."""
    moved = {m.obj for m in solve(checks, obs).moves}
    return {k: c["obj"] not in moved and not too_wide(obs["objects"][c["obj"]])
            for k, c in enumerate(checks) if hasattr(REGISTRY[c["check"]], "turn")}


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_a_turn_where_the_object_stands_makes_its_yaw_check_whole(seed):
    """Over generated fixture goals with a yaw check: the note on a check that a turn in place makes is still
    said (the prompt is as recorded) but not left undone; one on an object some move takes, or too wide to
    grasp (a learned turn held one it could grasp, so none is offered), stays undone."""
    draw, _ = _with("turns", seed)
    turn = _Learned("spin", {"cube_name": "cube_x", "angle": 0.5}, [{"check": "turned_by", "obj": "cube_x", "angle": 0.5}])
    d = decompose(draw.checks, draw.observation, [turn])
    made = _yaw_checked(draw.checks, draw.observation, d)
    goal = Goal.parse(draw.checks, draw.observation)
    for k, whole in made.items():
        said = [n for n in d.notes if n.startswith(goal.describe(k))]
        assert all(n in d.made_by_turns for n in said) == whole, (draw.checks[k], d.notes, d.made_by_turns)
        assert all(n not in d.undone() for n in said) == whole
    assert set(d.made_by_turns) <= set(d.notes)
    for t in d.turns:
        assert bool(t.call) == (not too_wide(draw.observation["objects"][t.obj]))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.booleans(), st.floats(-1.4, 1.4))
def test_a_task_of_turns_alone_is_the_learned_turns_calls(seed, absolute, angle):
    """A generated layout's graspable cube asked a yaw (or a turn from its start) is done by the learned turn,
    called with the angle rvlab computed: direct reuse needs no model; without a learned turn, it is planned."""
    draw = draw_fixture_goal(random.Random(seed))
    obs = draw.observation
    cubes = sorted(n for n, o in obs["objects"].items() if o["shape"] == "box" and not too_wide(o))
    cube = random.Random(seed).choice(cubes)
    check = ({"check": "yaw_is", "obj": cube, "yaw": round(angle, 3), "tol": 0.1} if absolute
             else {"check": "turned_by", "obj": cube, "angle": round(angle, 3), "tol": 0.1})
    turn = _Learned("spin", {"cube_name": "cube_x", "angle": 0.5}, [{"check": "turned_by", "obj": "cube_x", "angle": 0.5}])
    d = decompose([check], obs, [turn])
    calls = covering_calls(d)
    if not d.turns:  # met already (a yaw within its tolerance, modulo the cube's symmetry)
        assert evaluate(check, obs, obs).passed and calls is None
        return
    assert not d.undone() and len(d.turns) == 1
    assert [(c.skill, dict(c.kwargs)) for c in calls] == [("spin", {"cube_name": cube, "angle": d.turns[0].angle})]
    assert covering_calls(decompose([check], obs)) is None  # no learned turn: the planner writes it
