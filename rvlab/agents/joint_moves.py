"""A task's joint moves: which fixture's handle to carry how far, before the placements (a drawer or lid the
solver opened so that something can go in) and after them (each joint state the checks ask of the end: a
`_Joint` check, or the state an `in_container` check asks of its container), each with the learned skill that
makes such a move when the library holds one.

Why here and not in the model's code: a joint's travel depends on its limits, where it is now and what the
placements needed; the model is given the number (Code as Policies: rvlab resolves, the model writes the calls),
and a learned carry of the same kind of fixture is offered as the call, which is how an opened-then-closed
composite reuses the primitives the ladder taught (`Decomposition.joints`, shown by `prompt_text`)."""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Sequence

from rvlab.agents.ladder_fixtures import open_fraction_for
from rvlab.agents.prompts import SkillInfo
from rvlab.agents.skill_cover import learned
from rvlab.agents.subgoals import JOINT_KEYWORDS, JointMove, Obs
from rvlab.goals import vocabulary as ck
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.predicates_articulated import IsOpen

__all__ = ["accounted_for", "joint_moves"]


def accounted_for(checks: Sequence[Mapping[str, Any]], placed: set[str]) -> set[int]:
    """The checks the sub-goals and the joint moves make whole, so no note leaves them to the skill: those
    whose rest is their joint checks (`rest_is_joint`) once every object they move is among `placed`."""
    out = set()
    for k, check in enumerate(checks):
        pred = REGISTRY.get(str(check.get("check")))
        if pred is not None and getattr(pred, "rest_is_joint", False) and \
                all(o in placed for o in ck.moved_objects([check])):
            out.add(k)
    return out


def joint_moves(checks: Sequence[Mapping[str, Any]], observation: Obs, opened: Mapping[str, Any] | None = None,
                skills: Iterable[Any] = ()) -> list[JointMove]:
    """The moves in order: first each fixture `opened` (the solver's predicted `articulated` table, with the
    fixtures the placements need open) moved from its start, then each joint check not met in the state those
    leave, carried from there."""
    skills = list(skills)
    start = observation.get("articulated") or {}
    state = {name: dict(f) for name, f in start.items()}
    out: list[JointMove] = []
    for name, f in (opened or {}).items():
        if name in start and abs(float(f["joint_position"]) - float(start[name]["joint_position"])) > 1e-6:
            # as far as an open check asks of it (a drawer all its travel, as the solver placed its inside; a
            # lid short of its limit, near upright, where it stays open)
            target = IsOpen().target({"fraction": open_fraction_for(start[name])}, start[name])
            travel = round(target - float(start[name]["joint_position"]), 4)
            out.append(_move(name, start, travel, "before", skills))
            _carry(state[name], travel)
    for check in checks:
        pred = REGISTRY.get(str(check.get("check")))
        asks = getattr(pred, "joint_checks", None)
        for joint_check in (asks(check, observation) if asks is not None else []):
            now = {**observation, "articulated": state}
            travel = REGISTRY[joint_check["check"]].travel(joint_check, now)
            if travel is None:
                continue
            name = str(joint_check["obj"])
            out.append(_move(name, start, travel, "after" if opened else "", skills))
            _carry(state[name], travel)
    return out


def _carry(fixture: dict[str, Any], travel: float) -> None:
    """`fixture` (a row of the `articulated` table) with its joint carried by `travel`, within its limits."""
    lo, hi = (float(v) for v in fixture["limits"])
    q = min(hi, max(lo, float(fixture["joint_position"]) + travel))
    fixture["joint_position"], fixture["open_fraction"] = q, (q - lo) / (hi - lo)


def _move(name: str, table: Mapping[str, Any], travel: float, when: str, skills: list[Any]) -> JointMove:
    kind = str(table[name].get("kind", ""))
    if kind == "drawer":
        way = "out along its pull_direction (opening)" if travel > 0 else "in against its pull_direction (closing)"
        text = f"{name}: carry its handle {abs(travel):.3g} m {way}"
    else:
        way = "up round the hinge (opening)" if travel > 0 else "down round the hinge (closing)"
        text = f"{name}: carry its handle {abs(math.degrees(travel)):.0f} degrees {way}"
    covering = _covering(kind, travel, skills, {n: str(f.get("kind", "")) for n, f in table.items()})
    call = f'skills.call("{covering}", fixture="{name}", travel={travel:g})' if covering else ""
    return JointMove(name, kind, travel, f"{text} (travel={travel:g} from where it is now)", when, call)


def _covering(kind: str, travel: float, skills: list[Any], scene_kinds: Mapping[str, str]) -> str:
    """A learned skill that carries a fixture's joint: run() takes the fixture and the travel, and it was
    verified on a task whose checks asked a joint of the same kind of fixture; one verified in the same
    direction (opening, closing) first. "" when none."""
    ranked: list[tuple[int, str]] = []
    for skill in skills:
        info = SkillInfo.from_any(skill)
        if not set(JOINT_KEYWORDS) <= set(info.params):
            continue
        for check, learned_kind in _learned_joints(skill, scene_kinds):
            if learned_kind != kind:
                continue
            sign = _direction(check)
            ranked.append((0 if sign == 0 or sign == (1 if travel > 0 else -1) else 1, info.name))
    return min(ranked)[1] if ranked else ""


def _direction(check: Mapping[str, Any]) -> int:
    """The way the check's joint predicate moves a joint (`_Joint.direction`: +1 opens, -1 closes, 0 either)."""
    return int(getattr(REGISTRY.get(str(check.get("check"))), "direction", 0))


def _learned_joints(skill: Any, scene_kinds: Mapping[str, str]) -> list[tuple[Mapping[str, Any], str]]:
    """(joint check, its fixture's kind) of the task the skill was verified on, from its provenance: the kinds
    it recorded (`learned_moves.fixture_kinds`, loop.storing), else those of the fixtures of that name here."""
    task = learned(skill, "learned_task")
    if task is None:
        return []
    kinds = (learned(skill, "learned_moves") or {}).get("fixture_kinds") or scene_kinds
    out = []
    for check in task.get("checks") or []:
        if hasattr(REGISTRY.get(str(check.get("check"))), "travel") and str(check.get("obj")) in kinds:
            out.append((check, str(kinds[str(check.get("obj"))])))
    return out
