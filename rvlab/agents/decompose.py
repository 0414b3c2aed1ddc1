"""Decompose a task into sub-goals that one pick-and-place each achieves, computed from its checks.

Why: a small model fails a composite task on geometry it has to work out itself (both cubes set at the box
centre, so the second lands on the first; a tower whose upper cubes go on the table; a swap that drops a cube
onto the other). The checks already say where every moved object must end up, so the geometry is computed
here, for any task in the check vocabulary, and the planner composes the pieces (Code as Policies' "write each
undefined piece as its own step"): one sub-goal per moved object, in an order in which each target is free and
each support is already in place, each with the centre it must reach and the skill call that achieves it.
Where a learned skill covers a sub-goal (it was verified on a task of the same kind), the call uses it, re-
targeted by matching its defaults against the task it was learned on; otherwise the seed skill
`pick_and_place_cube`. Goals the sub-goals cannot express (lifted, height_of, order without targets) are named
in `notes`, so the planner knows what is left to it.

When a learned skill was verified on a task that moved several objects, one after another, each to its own
target (its keyword parameters are a list of object names and a list of targets, and their defaults are that
task's objects and targets), it can do every sub-goal of a new task of the same kind in one call: `whole_call`.
That is how the library compounds: a square is a line skill called with four targets, not a new loop. The
section ends with the run() keyword parameters that carry this task's values (copy-ready literals), because a
small model copies the defaults of whatever skill it sees first, and those belong to another task.

API: `decompose(checks, observation, skills=()) -> Decomposition` (plain data; `to_dict`, `prompt_text`,
`status(check_results)`: which sub-goals the attempt reached, judged by the checks of each).

Cut by job: `subgoals` (SubGoal, Decomposition and its prompt text), `subgoal_targets` (where each object must
end up), `subgoal_order` (the order of the moves, parking), `skill_cover` (the learned skill that covers a step,
or all of them); this module puts them together and words each step.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.agents.prompts import SkillInfo
from rvlab.agents.skill_cover import cover, cover_all
from rvlab.agents.subgoal_order import _order
from rvlab.agents.subgoal_targets import (_chosen_order_targets, _chosen_row_targets, _offset_targets, _resolve,
                                          _targets)
from rvlab.agents.subgoals import Decomposition, Obs, SEED_PLACE, SubGoal, _fmt, _r
from rvlab.goals.geometry import unchanged_objs
from rvlab.goals.solver import solve


def _seed_call(obj: str, target: Sequence[float]) -> str:
    return (f'skills.call("{SEED_PLACE}", cube_name="{obj}", target_xy={_fmt(target[:2])}, '
            f"target_z={_r(target[2]):g})")


def _text(obj: str, action: str, target: Sequence[float], bases: Sequence[str]) -> str:
    where = _fmt(target)
    if action == "stack_on":
        return f"{obj}: onto {' and '.join(bases)}, centre {where}"
    if action == "in_box":
        return f"{obj}: into the box at its own spot, centre {where}"
    if action == "out_of_the_way":
        return f"{obj}: out of the way first, to the free spot {where} (its target is taken)"
    return f"{obj}: on the table at {_fmt(target[:2])}, centre {where}"


def decompose(checks: Sequence[Mapping[str, Any]], observation: Obs, skills: Iterable[Any] = (),
              solver_fallback: bool = True) -> Decomposition:
    """Sub-goals for a task's (normalised) checks in this scene; empty when the checks fix no target and the goal
    solver finds none either. `solver_fallback=False`: the rules alone, as before the solver (the recorded
    sessions' prompts were made with them; tests/test_goals_decompose.py shows the two agree on every recorded
    task)."""
    objects = observation.get("objects") or {}
    valid = [c for c in checks if str(c.get("check")) in ck.PREDICATES]
    if not valid or any(o not in objects for o in ck.moved_objects(valid)):
        return Decomposition()
    want, uncovered = _targets(valid, observation)
    kept = {o for c in valid if c.get("check") == "unchanged" for o in unchanged_objs(c, observation)}
    _chosen_row_targets(valid, want, observation, kept)
    _offset_targets(valid, want, observation, kept)
    _chosen_order_targets(valid, want, observation, kept)
    final, action, notes = _resolve(want, observation)
    moved = set(ck.moving_objects(valid))
    for c in uncovered:  # a row or an order is implied when every object in it has a target or stays put
        objs = c.get("objs") or [c.get("obj")]
        if not (c.get("check") in ("aligned", "spacing", "order") and
                all(o in final or (o not in want and o not in moved) for o in objs)):
            notes.insert(0, f"{c['check']}({', '.join(f'{k}={v}' for k, v in c.items() if k != 'check')}) is not a "
                         "sub-goal: make sure the skill achieves it")
    if not final:
        solved = _solved_steps(valid, observation) if solver_fallback else None
        if solved is None:
            return Decomposition(notes=notes)
        return _subgoals(*solved, valid, observation, skills, [])  # the solver's sub-goals achieve what was noted
    steps, order_notes = _order(final, action, want, observation)
    notes += order_notes
    bases_of = {o: list(w.get("on") or []) for o, w in want.items()}
    return _subgoals(steps, bases_of, valid, observation, skills, notes)


def _solved_steps(valid: Sequence[Mapping[str, Any]], observation: Obs
                  ) -> tuple[list[tuple[str, list[float], str]], dict[str, list[str]]] | None:
    """The goal solver's moves (rvlab.goals.solver) as steps, for goals the rules above give no sub-goal at all;
    None when it has none either (impossible, or left to the skill)."""
    solution = solve(valid, observation)
    if solution.status != "solved" or not solution.moves:
        return None
    steps = [(m.obj, list(m.target), {"park": "out_of_the_way"}.get(m.kind, m.kind)) for m in solution.moves]
    return steps, {m.obj: list(m.supports) for m in solution.moves if m.kind == "stack_on"}


def _subgoals(steps: Sequence[tuple[str, Sequence[float], str]], bases_of: Mapping[str, list[str]],
              valid: Sequence[Mapping[str, Any]], observation: Obs, skills: Iterable[Any],
              notes: list[str]) -> Decomposition:
    """One sub-goal per step, each with its call (a learned skill that covers it, else the seed skill), and the
    one call of a learned sequence skill that does them all, when one does."""
    skills = list(skills)
    boxed = sum(1 for _, _, a in steps if a == "in_box")
    out = Decomposition(notes=notes)
    for i, (obj, target, act) in enumerate(steps, 1):
        bases = list(bases_of.get(obj) or []) if act == "stack_on" else []
        support = bases[0] if act == "stack_on" and len(bases) == 1 else None
        # rests across several: only the seed call expresses that
        call, by = _seed_call(obj, target), SEED_PLACE
        for skill in skills:
            learned = cover(act, obj, target, support, skill, boxed == 1)
            if learned:
                call, by = learned, SkillInfo.from_any(skill).name
                break
        judged = [] if act == "out_of_the_way" else [k for k, c in enumerate(valid) if obj in ck.moved_objects([c])]
        out.subgoals.append(SubGoal(i, obj, act, list(target), support, _text(obj, act, target, bases), by, call,
                                    judged, _seed_call(obj, target)))
    for skill in skills:
        whole = cover_all(steps, observation, skill)
        if whole:
            out.whole_call, out.whole_by = whole, SkillInfo.from_any(skill).name
            break
    return out
