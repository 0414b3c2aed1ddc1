"""Decompose a task into sub-goals that one pick-and-place each achieves: the goal solver's moves, worded.

Why: a small model fails a composite task on geometry it has to work out itself (both cubes set at the box
centre, so the second lands on the first; a tower whose upper cubes go on the table; a swap that drops a cube
onto the other). The checks already say where every moved object must end up, so the geometry is computed by
one solver over the predicates' declared constraints (`rvlab.goals.solver.solve`; no rule here knows a
predicate or a combination of them), and the planner composes the pieces (Code as Policies' "write each
undefined piece as its own step"): one sub-goal per move, in the solver's order (supports first, a parking
move when targets block), each with the centre it must reach and the skill call that achieves it. What the
solver cannot place is said in `notes`: a goal it proves impossible (the checks in conflict, no sub-goal), or
checks it leaves to the skill, each with why (a lift must be held up; a check that puts no constraint on where
objects end is no pick-and-place).

Where a learned skill covers a sub-goal (it was verified on a task of the same kind), the call uses it, re-
targeted by matching its defaults against the task it was learned on; otherwise the seed skill
`pick_and_place_cube`. When a learned skill was verified on a task that moved several objects, one after
another, each to its own target, it can do every sub-goal of a new task of the same kind in one call
(`whole_call`): a square is a line skill called with four targets, not a new loop. A composite verified on a
task of this kind with another object (a cube into the drawer and the drawer shut) does the whole task, its
joint moves, pushes and turns included (`whole_moves`); each push and turn carries a learned push's or turn's
call as each joint move carries a learned carry's (`joint_moves`). The section ends with the
run() keyword parameters that carry this task's values (copy-ready literals), because a small model copies
the defaults of whatever skill it sees first, and those belong to another task.

API: `decompose(checks, observation, skills=()) -> Decomposition` (plain data; `to_dict`, `prompt_text`,
`status(check_results)`: which sub-goals the attempt reached, judged by the checks of each).

Cut by job: `subgoals` (SubGoal, Decomposition and its prompt text, the figures' format), `skill_cover` (the
learned skill that covers a step, or all of them); this module asks the solver and words each step.
"""

from __future__ import annotations

from dataclasses import replace
from typing import AbstractSet as Set, Any, Iterable, Mapping, Sequence

from rvlab.agents.joint_moves import accounted_for, joint_moves
from rvlab.agents.ladder_fixtures import too_wide
from rvlab.agents.prompts import SkillInfo
from rvlab.agents.skill_cover import cover, cover_all, cover_push, cover_task, cover_turn, task_asks
from rvlab.agents.subgoals import SEED_PLACE, Decomposition, Obs, PushMove, SubGoal, TurnMove, fmt, rounded
from rvlab.goals import vocabulary as ck
from rvlab.goals.constraints import AtHeight, Constraint, Raised
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.solver import Goal, Solution, solve

ACTIONS = {"place": "place", "stack_on": "stack_on", "in_box": "in_box", "park": "out_of_the_way"}
"""The solver's move kinds as the sub-goals' actions (a parking move is set 'out of the way')."""


def _seed_call(obj: str, target: Sequence[float]) -> str:
    return (f'skills.call("{SEED_PLACE}", cube_name="{obj}", target_xy={fmt(target[:2])}, '
            f"target_z={rounded(target[2]):g})")


def _text(obj: str, action: str, target: Sequence[float], bases: Sequence[str]) -> str:
    where = fmt(target)
    if action == "stack_on":
        return f"{obj}: onto {' and '.join(bases)}, centre {where}"
    if action == "in_box":
        return f"{obj}: into the box at its own spot, centre {where}"
    if action == "place" and bases:
        return f"{obj}: into {bases[0]}, opened first, centre {where}"
    if action == "out_of_the_way":
        return f"{obj}: out of the way first, to the free spot {where} (its target is taken)"
    return f"{obj}: on the table at {fmt(target[:2])}, centre {where}"


def _why_left(constraints: Sequence[Constraint]) -> str:
    """Why the solver could not make a check a sub-goal, from what the check constrains (not which check it is)."""
    if not constraints:
        return "it puts no constraint on where objects end, so it is no pick-and-place"
    if any(isinstance(c, (Raised, AtHeight)) for c in constraints):
        return "nothing the object can rest on holds it at that height, so it must be held up"
    return "no reachable placement meets it together with the other checks"


def _notes(solution: Solution, goal: Goal, accounted: Set[int] = frozenset()) -> list[str]:
    """What is left to the skill, said honestly: the conflict of an impossible goal, or each check the solver
    left (or that constrains nothing) with why; none for a check the joint moves make whole (`accounted`)."""
    if solution.status in ("unsatisfiable", "invalid"):
        return list(solution.notes)
    if solution.status == "partial":  # the solver's own notes say what the skill does (and in which order)
        own = [n for k, n in zip(solution.left, solution.notes) if k not in accounted] \
            if len(solution.left) == len(solution.notes) else list(solution.notes)
        return own + [
            f"{goal.describe(k)} is not a sub-goal ({_why_left([])}): make sure the skill achieves it"
            for k, pred in enumerate(goal.preds) if pred.goal and k not in accounted
            and not any(c.source == k for c in goal.constraints)]
    left = list(solution.left) if solution.status == "left_to_skill" else []
    left += [k for k, pred in enumerate(goal.preds) if pred.goal and k not in left
             and not any(c.source == k for c in goal.constraints)]
    return [f"{goal.describe(k)} is not a sub-goal ({_why_left([c for c in goal.constraints if c.source == k])}): "
            "make sure the skill achieves it" for k in sorted(left) if k not in accounted]


def decompose(checks: Sequence[Mapping[str, Any]], observation: Obs, skills: Iterable[Any] = ()) -> Decomposition:
    """Sub-goals for a task's (normalised) checks in this scene: the solver's moves; none (with the reason in
    `notes`) when it proves the goal impossible or leaves it to the skill."""
    objects = observation.get("objects") or {}
    valid = [c for c in checks if str(c.get("check")) in ck.PREDICATES]
    if not valid or any(o not in objects for o in ck.moved_objects(valid)):
        return Decomposition()
    solution = solve(valid, observation)
    if solution.status == "unsatisfiable":  # no move of any kind is worth making: the checks' conflict is said
        return Decomposition(notes=list(solution.notes))
    # an object the open fingers cannot straddle is pushed, never picked: its move is the skill's, said so
    pushed = {m.obj for m in solution.moves if too_wide(objects[m.obj])}
    skills = list(skills)
    pushes = [_push(m.obj, m.target, skills) for m in solution.moves if m.obj in pushed]
    moves = [m for m in solution.moves if m.obj not in pushed]
    placing = solution.status in ("solved", "partial")
    opened = (solution.predicted or {}).get("articulated") if placing else None
    joints = joint_moves(valid, observation, opened if moves else None, skills)
    turns = [_turn(str(c["obj"]), angle, objects, skills) for c in valid
             if (angle := _turn_of(c, observation)) is not None]
    accounted = accounted_for(valid, {m.obj for m in moves}) if placing or not ck.moved_objects(valid) else set()
    goal = Goal.parse(valid, observation)
    notes = _notes(solution, goal, accounted)
    undone = _notes(solution, goal, accounted | _turned_in_place(valid, objects, {m.obj for m in solution.moves}))
    made_by_turns = [n for n in notes if n not in undone]
    if solution.status not in ("solved", "partial") or not moves:
        return Decomposition(notes=notes, pushes=pushes, joints=joints, turns=turns, made_by_turns=made_by_turns)
    steps = [(m.obj, list(m.target), ACTIONS[m.kind]) for m in moves]
    # a place move with supports is one into a fixture's interior (its level names the fixture)
    bases_of = {m.obj: list(m.supports) for m in moves if m.kind in ("stack_on", "place") and m.supports}
    out = replace(_subgoals(steps, bases_of, valid, observation, skills, notes, set(solution.left)), pushes=pushes,
                  joints=joints, turns=turns, made_by_turns=made_by_turns)
    return _whole_task(out, valid, observation, skills) if (joints or pushes or turns) else out


def _whole_task(d: Decomposition, valid: Sequence[Mapping[str, Any]], observation: Obs,
                skills: Sequence[Any]) -> Decomposition:
    """`d` with the one call of a learned skill that does the whole task, its joint moves, pushes and turns
    included (`cover_task`), when one does. Only for a task with such moves and one placement: without them
    `cover` and `cover_all` already say which skills do the placements."""
    asks = task_asks(valid, observation) if len(d.subgoals) == 1 and not d.undone() else None
    if asks is None:
        return d
    s = d.subgoals[0]
    for skill in skills:
        whole = cover_task(asks, s.obj, s.target, skill)
        if whole:
            return replace(d, whole_call=whole, whole_by=SkillInfo.from_any(skill).name, whole_moves=True)
    return d


def _push(obj: str, target: Sequence[float], skills: Sequence[Any]) -> PushMove:
    """The push of a too-wide object to the solver's target, with the first learned push that makes it."""
    xy = [rounded(v) for v in list(target)[:2]]
    return PushMove(obj, xy, next((c for skill in skills if (c := cover_push(obj, xy, skill))), ""))


def _graspable(obj: str, objects: Mapping[str, Any]) -> bool:
    """The open fingers can straddle it: what a learned turn (verified on an object it picked up) can turn."""
    return obj in objects and not too_wide(objects[obj])


def _turn(obj: str, angle: float, objects: Mapping[str, Any], skills: Sequence[Any]) -> TurnMove:
    """The turn of an object where it stands, with the first learned turn that makes it; none for an object
    the fingers cannot grasp (`_graspable`)."""
    graspable = _graspable(obj, objects)
    return TurnMove(obj, angle, next((c for skill in skills if graspable and (c := cover_turn(obj, angle, skill))), ""))


def _turned_in_place(valid: Sequence[Mapping[str, Any]], objects: Mapping[str, Any], moved: Set[str]) -> set[int]:
    """The yaw checks a turn where the object stands makes whole: its predicate computes the turn (`turn`), no
    move of the solver's places, parks or pushes the object (the turn is from its yaw now), and the fingers can
    grasp it."""
    return {k for k, c in enumerate(valid) if getattr(REGISTRY.get(str(c.get("check"))), "turn", None) is not None
            and (obj := str(c.get("obj"))) not in moved and _graspable(obj, objects)}


def _turn_of(check: Mapping[str, Any], observation: Obs) -> float | None:
    """The turn a yaw check asks of its object from now (its predicate's `turn`); None for any other check."""
    turn = getattr(REGISTRY.get(str(check.get("check"))), "turn", None)
    return turn(check, observation) if turn is not None else None


def _subgoals(steps: Sequence[tuple[str, Sequence[float], str]], bases_of: Mapping[str, list[str]],
              valid: Sequence[Mapping[str, Any]], observation: Obs, skills: Iterable[Any],
              notes: list[str], skill_checks: Set[int] = frozenset()) -> Decomposition:
    """One sub-goal per step, each with its call (a learned skill that covers it, else the seed skill), and the
    one call of a learned sequence skill that does them all, when one does. A step is judged by the checks on
    its object the placement achieves, not by those left to the skill (`skill_checks`: a joint's final state is
    set after the step)."""
    skills = list(skills)
    boxed = sum(1 for _, _, a in steps if a == "in_box")
    out = Decomposition(notes=notes)
    for i, (obj, target, act) in enumerate(steps, 1):
        bases = list(bases_of.get(obj) or []) if act in ("stack_on", "place") else []
        support = bases[0] if act == "stack_on" and len(bases) == 1 else None
        # rests across several: only the seed call expresses that
        call, by = _seed_call(obj, target), SEED_PLACE
        for skill in skills:
            learned = cover(act, obj, target, support, skill, boxed == 1)
            if learned:
                call, by = learned, SkillInfo.from_any(skill).name
                break
        judged = [] if act == "out_of_the_way" else [k for k, c in enumerate(valid)
                                                     if obj in ck.moved_objects([c]) and k not in skill_checks]
        out.subgoals.append(SubGoal(i, obj, act, list(target), support, _text(obj, act, target, bases), by, call,
                                    judged, _seed_call(obj, target)))
    for skill in skills:
        whole = cover_all(steps, observation, skill)
        if whole:
            out.whole_call, out.whole_by = whole, SkillInfo.from_any(skill).name
            break
    return out
