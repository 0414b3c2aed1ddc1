"""The code direct reuse writes (rvlab.loop.direct_reuse), over generated goals: whenever learned skills cover
every sub-goal of a drawn goal, the code is a skill that passes the same validation as planned code and makes
exactly the decomposition's calls, in order (a placement only the seed skill covers as its seed call); whenever
every sub-goal is left to the seed skill (or a learned skill is not verified by checks), there is no direct-reuse
code. No LLM, no physics (the end-to-end runs are in
tests/test_loop_direct_reuse.py)."""

from __future__ import annotations

import random
from types import SimpleNamespace

from hypothesis import given, settings
from hypothesis import strategies as st

from rvlab.agents.curriculum import TaskProposal
from rvlab.agents.decompose import decompose
from rvlab.agents.planner import Planner
from rvlab.goals.generate import draw_goal
from rvlab.agents.covering import covering_calls, parse_call
from rvlab.loop.direct_reuse import build_reuse
from rvlab.skillcode import parse_code


def learned(name: str, params: dict, checks: list[dict], verdict: str = "success", judged: bool = True):
    """A library record as the loop stores it: learned on a one-object task with `checks`."""
    provenance = SimpleNamespace(source="learned", verdict=verdict, checks=[{"passed": True}] if judged else [],
                                 extra={"learned_task": {"name": f"{name}_task", "checks": checks}})
    return SimpleNamespace(name=name, version=2, ref=f"{name}@2", params=params, provenance=provenance,
                           status="unverified", description="", tags=[], accepts_any_kwargs=False)


PLACE = learned("set_cube_down", {"cube_name": "cube_red", "target_xy": [0.5, 0.1]},
                [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1]}])
STACK = learned("put_cube_on", {"top": "cube_red", "bottom": "cube_blue"},
                [{"check": "on_top", "a": "cube_red", "b": "cube_blue"}])
SKILLS = [PLACE, STACK]
SEED = SimpleNamespace(name="pick_and_place_cube", version=1, ref="pick_and_place_cube@1", params={},
                       provenance=SimpleNamespace(source="seed", verdict=None, checks=[], extra={}),
                       status="verified", description="", tags=[], accepts_any_kwargs=False)
LIBRARY = [*SKILLS, SEED]  # what the loop lists: the learned skills and the seed ones


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2**31))
def test_covered_goals_get_valid_code_making_the_decompositions_calls(seed):
    goal = draw_goal(random.Random(seed))
    decomposition = decompose(goal.checks, goal.observation, SKILLS)
    reuse = build_reuse(decomposition, LIBRARY)
    # a placement only the seed skill covers goes beside learned ones; the seed skill's placements alone do not
    covered = bool(decomposition.subgoals) and not decomposition.notes and (
        bool(decomposition.whole_call) or any(s.covered_by != "pick_and_place_cube" for s in decomposition.subgoals))
    assert (reuse is not None) == covered
    if reuse is None:
        return
    wanted = [decomposition.whole_call] if decomposition.whole_call else [s.call for s in decomposition.subgoals]
    assert [c for c in reuse.calls] == [parse_call(c) for c in wanted]
    proposal = TaskProposal.from_dict({"name": "drawn", "description": "a drawn goal", "checks": goal.checks})
    checked = Planner.validate(reuse.code, proposal, goal.observation, SKILLS,
                               [s.name for s in SKILLS] + ["pick_and_place_cube"], callable_skills=SKILLS,
                               decomposition=decomposition)
    assert checked.problems == []
    assert list(parse_code(reuse.code).called) == list(dict.fromkeys(c.skill for c in reuse.calls))
    assert reuse.refs == tuple(dict.fromkeys(f"{c.skill}@{1 if c.skill == SEED.name else 2}" for c in reuse.calls))


def test_a_skill_not_verified_by_checks_is_not_reused():
    checks = [{"check": "near_xy", "obj": "cube_green", "xy": [0.42, 0.2]}]
    obs = draw_goal(random.Random(1)).observation
    for doubtful in (learned("set_cube_down", PLACE.params, PLACE.provenance.extra["learned_task"]["checks"],
                             verdict="failure"),
                     learned("set_cube_down", PLACE.params, PLACE.provenance.extra["learned_task"]["checks"],
                             judged=False)):
        decomposition = decompose(checks, obs, [doubtful])
        if decomposition.subgoals and decomposition.subgoals[0].covered_by == "set_cube_down":
            assert covering_calls(decomposition) is not None and build_reuse(decomposition, [doubtful]) is None


def run_defaults(code: str) -> dict:
    import ast

    run = next(n for n in ast.parse(code).body if isinstance(n, ast.FunctionDef) and n.name == "run")
    names = [a.arg for a in run.args.args][1:]  # after robot
    return dict(zip(names, (ast.literal_eval(d) for d in run.args.defaults)))


def test_steps_of_one_skill_become_a_sequence_skill_and_mixed_steps_get_numbered_parameters():
    from rvlab.agents.skill_cover import sequence_params
    from rvlab.agents.covering import Call
    from rvlab.loop.direct_reuse import reuse_code

    row = reuse_code([Call("a", (("cube_name", "cube_red"), ("target_xy", [0.4, 0.1]), ("clearance", 0.04))),
                      Call("a", (("cube_name", "cube_blue"), ("target_xy", [0.5, -0.1]), ("clearance", 0.04)))])
    assert list(parse_code(row).called) == ["a"]
    defaults = run_defaults(row)
    assert defaults == {"cube_names": ["cube_red", "cube_blue"], "targets": [[0.4, 0.1], [0.5, -0.1]],
                        "clearance": 0.04}
    # the shape `cover_all` offers again as one call for a later task of the same kind
    assert sequence_params(SimpleNamespace(name="row", params=defaults)) is not None
    mixed = reuse_code([Call("a", (("cube_name", "cube_red"), ("target_xy", [0.4, 0.1]))),
                        Call("b", (("top", "cube_blue"), ("bottom", "cube_red")))])
    assert list(parse_code(mixed).called) == ["a", "b"]
    assert run_defaults(mixed) == {"step1_cube_name": "cube_red", "step1_target_xy": [0.4, 0.1],
                                   "step2_top": "cube_blue", "step2_bottom": "cube_red"}


def test_a_resumed_task_whose_first_attempt_was_direct_reuse_keeps_every_planned_retry():
    from rvlab.runs.fold import AttemptRecord, TaskRecord
    from rvlab.runs.resume import resume_point

    failed = {"success": False, "checks": [{"name": "near_xy", "passed": False, "detail": "cube_green 9 cm off"}],
              "checks_passed": False, "reason": "a check failed"}
    task = {"name": "green_to_spot", "description": "x", "checks": [], "difficulty": 1}

    def record(*reused: str) -> TaskRecord:
        attempts = {n: AttemptRecord(n, code="...", started=True, result={"ok": True}, verdict=failed, reused=r)
                    for n, r in enumerate(reused, 1)}
        return TaskRecord(0, proposal=task, approved=task, attempts=attempts)

    direct_then_planned = resume_point(record("place_cube_at@1", "", ""), retries=3)
    assert (direct_then_planned.next_attempt, direct_then_planned.reused_first) == (4, True)
    assert not direct_then_planned.decided  # one planned retry is still to come
    assert direct_then_planned.stats.reused == "place_cube_at@1"
    assert resume_point(record("place_cube_at@1", "", "", ""), retries=3).decided  # all three planned ran
    planned_only = resume_point(record("", "", ""), retries=3)
    assert planned_only.decided and not planned_only.reused_first
