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
from rvlab.goals.predicates import REGISTRY, evaluate, normalize
from rvlab.goals.predicates_articulated import joint_conflict
from rvlab.goals.solver import conflict, solve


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
    if joint_conflict(joints, obs) is not None:  # one joint asked two states no position meets: refused, no move
        assert d.joints == [] and d.notes and conflict(joints, obs) is not None
        return
    assert [j.fixture for j in d.joints] == [c["obj"] for c in failing]
    assert all(j.kind == obs["articulated"][j.fixture]["kind"] for j in d.joints)
    if len(failing) == 1 and not d.subgoals:  # the prompt's parameters line: that fixture and its travel
        assert d.parameter_names() == ["fixture", "travel"] and f'"{failing[0]["obj"]}"' in d.parameters()


def _into_closed(seed: int):
    """A generated fixture goal with its first fixture asked to hold one more object, shut."""
    rng = random.Random(seed)
    while True:
        draw = draw_fixture_goal(rng)
        inside = [c for c in draw.checks if c["check"] == "in_container" and c["container"] in draw.observation["articulated"]]
        if inside:
            return draw, inside


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_a_fixture_something_goes_into_is_opened_before_and_set_after(seed):
    """Whatever else the goal asks: a closed fixture an object is placed into is carried open before the
    placements, and each joint state the goal asks of the end (its own joint checks, an inside's state) is
    met by carrying it on from there: replaying the moves' travels from the start meets every one."""
    draw, inside = _into_closed(seed)
    obs = draw.observation
    d = decompose(draw.checks, obs)
    if joint_conflict(draw.checks, obs) is not None:  # refused: see test_joint_states_no_position_meets_...
        assert not (d.joints or d.subgoals)
        return
    if not d.subgoals:
        return  # the placement part is left to the skill: no order of joint moves to check
    placed = {c["container"] for c in inside if any(s.obj == c["obj"] for s in d.subgoals)}
    before = [j for j in d.joints if j.when == "before"]
    assert {j.fixture for j in before} == {f for f in placed if obs["articulated"][f]["open_fraction"] < 0.5}
    assert all(j.travel > 0 for j in before)
    end = obs
    for j in d.joints:
        end = _with_joint(end, j.fixture, float(end["articulated"][j.fixture]["joint_position"]) + j.travel)
    asked = [jc for check in draw.checks if hasattr(REGISTRY[check["check"]], "joint_checks")
             for jc in REGISTRY[check["check"]].joint_checks(check, obs)]
    for joint_check in asked:
        assert evaluate(joint_check, obs, end).passed, (joint_check, d.joints)


class _Learned:
    """A library record as the decomposition reads it: run()'s keywords and the task it was verified on."""
    def __init__(self, name, params, checks):
        self.name, self.kwargs, self.description = name, params, ""
        self.provenance = type("P", (), {"extra": {"learned_task": {"checks": checks}}})()


def test_a_joint_move_calls_a_learned_carry_of_the_same_kind_of_fixture_the_same_way_first():
    draw = next(d for d in (draw_fixture_goal(random.Random(s)) for s in range(200))
                if any(f["kind"] == "drawer" for f in d.observation["articulated"].values()))
    obs = draw.observation
    drawer = next(n for n, f in obs["articulated"].items() if f["kind"] == "drawer")
    lid = next((n for n, f in obs["articulated"].items() if f["kind"] == "lid_box"), None)
    params = {"fixture": drawer, "travel": 0.05}
    library = [_Learned("shut_it", params, [{"check": "is_closed", "obj": drawer}]),
               _Learned("pull_it", params, [{"check": "is_open", "obj": drawer, "fraction": 0.8}]),
               _Learned("place_it", {"cube_name": "cube_red", "target_xy": [0.5, 0.0]}, [])]
    d = decompose([{"check": "is_open", "obj": drawer, "fraction": 0.8}], obs, library)
    assert [j.call for j in d.joints] == [f'skills.call("pull_it", fixture="{drawer}", travel={d.joints[0].travel:g})']
    if lid is not None:  # a drawer's carry is no lid's
        d = decompose([{"check": "is_open", "obj": lid, "fraction": 0.5}], obs, library)
        assert [j.call for j in d.joints] == [""]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(-3.0, 3.0))
def test_a_cube_turned_by_its_turn_meets_its_yaw_check(seed, start_yaw):
    """A yaw check's `turn` (the angle the prompt gives the model) is right from any start yaw: the object
    turned by it meets the check; None only where the check holds already."""
    draw = draw_fixture_goal(random.Random(seed))
    obs = copy.deepcopy(draw.observation)
    cubes = [n for n, o in obs["objects"].items() if o["shape"] == "box" and abs(o["size"][0] - o["size"][1]) < 1e-6]
    obs["objects"][cubes[0]]["yaw"] = start_yaw
    for check in ({"check": "yaw_is", "obj": cubes[0], "yaw": round(start_yaw / 3, 3), "tol": 0.1, "symmetry": None},
                  {"check": "turned_by", "obj": cubes[0], "angle": 1.2, "tol": 0.1}):
        turn = REGISTRY[check["check"]].turn(check, obs)
        assert (turn is None) == evaluate(check, obs, obs).passed
        if turn is not None:
            post = copy.deepcopy(obs)
            post["objects"][cubes[0]]["yaw"] = start_yaw + turn
            assert evaluate(check, obs, post).passed, (check, turn)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.1, 1.0), st.floats(0.01, 0.09), st.booleans())
def test_joint_states_no_position_meets_together_are_refused_naming_both_checks(seed, fraction, closed_tol, inside):
    """Over generated fixture goals: a fixture asked open (at least `fraction`) and closed (at most `closed_tol`)
    at once, by its own checks or by an inside's state, is a conflict the solver proves and names before
    anything runs; asked open and to a position within that opening, it is none."""
    draw = draw_fixture_goal(random.Random(seed))
    obs = draw.observation
    fixture = sorted(obs["articulated"])[seed % len(obs["articulated"])]
    lo, hi = (float(v) for v in obs["articulated"][fixture]["limits"])
    cube = next(n for n, o in obs["objects"].items() if max(o["size"][:2]) <= 0.06)
    shut = ({"check": "in_container", "obj": cube, "container": fixture, "state": "closed"} if inside
            else {"check": "is_closed", "obj": fixture, "tol": round(closed_tol, 3)})
    opened = {"check": "is_open", "obj": fixture, "fraction": round(fraction, 3)}
    checks = [normalize(c)[0] for c in (opened, shut)]
    found = conflict(checks, obs)
    assert found is not None and found.checks == (0, 1)
    assert solve(checks, obs).status == "unsatisfiable" and decompose(checks, obs).joints == []
    within = normalize({"check": "joint_at", "obj": fixture, "value": round(hi - 0.001, 4), "tol": 0.001})[0]
    assert joint_conflict([checks[0], within], obs) is None
