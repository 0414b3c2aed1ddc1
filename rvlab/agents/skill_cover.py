"""Which learned skill covers a sub-goal: one verified on a task of the same kind, re-targeted by matching its
defaults against the task it was learned on (`cover`), and a sequence skill (a list of names and a list of
targets) that does every sub-goal in one call (`cover_all`). Part of `rvlab.agents.decompose`; the planner and
the skill checks read `sequence_params` / `sequence_lists`."""

from __future__ import annotations

import json
from typing import Any, Mapping, Sequence

from rvlab.agents.prompts import SkillInfo
from rvlab.agents.subgoals import PUSH_KEYWORDS, TURN_KEYWORDS, Obs, rounded
from rvlab.goals import vocabulary as ck
from rvlab.goals.check import Check, parse_check
from rvlab.goals.constraints import RestsOn
from rvlab.goals.predicates import REGISTRY, named_point
from rvlab.goals.table import object_height


# ------------------------------------------------------------------------------------------ coverage

def learned(skill: Any, key: str) -> Mapping[str, Any] | None:
    """One table of what the store recorded of the task a skill was verified on (`learned_task`: its proposal;
    `learned_moves`: what it pushed, its fixtures' kinds; loop.storing), or None when it has none."""
    extra = getattr(getattr(skill, "provenance", None), "extra", None) or {}
    value = extra.get(key) if isinstance(extra, Mapping) else None
    return value if isinstance(value, Mapping) else None


def _learned_task(skill: Any) -> Mapping[str, Any] | None:
    return learned(skill, "learned_task")


def pushed_when_learned(skill: Any) -> bool:
    """Whether the task the skill was verified on moved an object too wide to grasp (it pushed it: loop.storing
    records `learned_moves.pushed`): such a skill covers no pick-and-place sub-goal."""
    return bool((learned(skill, "learned_moves") or {}).get("pushed"))


def _learned_checks(skill: Any) -> list[Check] | None:
    """The checks of the task the skill was learned on, typed (a check of no registered predicate is passed
    over); None when it has no learned task or one of its checks does not validate (then nothing says what the
    skill did)."""
    task = _learned_task(skill)
    if task is None:
        return None
    out: list[Check] = []
    for raw in task.get("checks") or []:
        if str(raw.get("check")) in REGISTRY:
            check, _ = parse_check(raw)
            if check is None:
                return None
            out.append(check)
    return out


def _params(skill: Any) -> dict[str, Any]:
    return dict(SkillInfo.from_any(skill).params)


def is_position(value: Any, bools: bool = False) -> bool:
    """An [x, y] or [x, y, z] list of numbers (a skill's default place: a call must re-target it). True and False
    count as numbers only with `bools`, which keeps `sequence_params`' targets test as it always was (the robot
    API refuses them as coordinates)."""
    return isinstance(value, list) and len(value) in (2, 3) and all(
        isinstance(v, (int, float)) and (bools or not isinstance(v, bool)) for v in value)


def _close(a: Any, b: Sequence[float]) -> bool:
    return isinstance(a, list) and len(a) >= 2 and all(isinstance(v, (int, float)) for v in a) and \
        all(abs(float(x) - float(y)) < 1e-3 for x, y in zip(a, b))


def cover(step_action: str, obj: str, target: Sequence[float], support: str | None, skill: Any,
          alone: bool) -> str | None:
    """A `skills.call(...)` of a learned skill re-targeted to this sub-goal, or None when it does not cover it.

    A skill covers a sub-goal when it was learned on a task that moved one object in the same way (every goal
    check of that task is met by one pick-and-place of this step's kind, as its constraints declare:
    `Check.one_move`), and every default that names that task's object, support or target maps onto this
    sub-goal's. `alone`: the object is the only one this task puts in its place (the box)."""
    checks = _learned_checks(skill)
    if checks is None or pushed_when_learned(skill):
        return None
    moved = ck.moved_objects(checks)
    moves = {c.one_move for c in checks if c.goal}  # how one pick-and-place meets each goal check (None: it does not)
    if len(moved) != 1 or len(moves) != 1:
        return None
    (how,) = moves
    if how is None or how.move != step_action:
        return None
    learned_obj = moved[0]
    rests = [c.supports for check in checks for c in check.own_constraints() if isinstance(c, RestsOn)]
    if any(len(supports) != 1 for supports in rests):
        return None  # learned resting across several supports: a sub-goal's call names one (several: the seed's)
    learned_support = rests[0][0] if rests else None
    learned_xy = next((list(p[:2]) for p in (c.named_point for c in checks) if p is not None), None)
    args: dict[str, Any] = {}
    targeted = supported = False
    for name, default in _params(skill).items():
        if default == learned_obj:
            args[name] = obj
        elif learned_support is not None and default == learned_support:
            if support is None:
                return None
            args[name] = support
            supported = True
        elif learned_xy is not None and _close(default, learned_xy):
            args[name] = [rounded(target[0]), rounded(target[1])] + ([rounded(target[2])] if len(default) > 2 else [])
            targeted = True
    if obj not in args.values():
        return None
    if any(is_position(default) and name not in args for name, default in _params(skill).items()):
        return None  # a position of the learned task that this sub-goal cannot re-target (a support's old spot)
    if learned_support not in (None, support) and not supported:
        return None  # no parameter re-targets the learned support: the object would go onto the old one
    if how.point and not targeted:
        return None  # the learned check wrote the point: a skill not re-targeted to it sets the object at the old one
    if how.shared and not alone:
        return None  # it sets the object where it set the learned one: others sharing the place need their own spots
    name = SkillInfo.from_any(skill).name
    body = ", ".join(f"{k}={json.dumps(v)}" for k, v in args.items())
    return f'skills.call("{name}", {body})'


def sequence_lists(params: Mapping[str, Any], min_len: int = 1, bools: bool = False
                   ) -> tuple[tuple[str, list[str]], tuple[str, list[Any]]] | None:
    """((names keyword, its default), (targets keyword, its default)) when run()'s defaults hold exactly one list
    of object names and exactly one list of targets (each `is_position`), both at least `min_len` long; their
    lengths may differ (`sequence_params` wants them equal, `pairing_problems` refuses them when they are not)."""
    names = [(k, v) for k, v in params.items()
             if isinstance(v, list) and len(v) >= min_len and all(isinstance(n, str) for n in v)]
    targets = [(k, v) for k, v in params.items()
               if isinstance(v, list) and len(v) >= min_len and all(is_position(t, bools) for t in v)]
    if len(names) != 1 or len(targets) != 1:
        return None
    return names[0], targets[0]


def sequence_params(skill: Any) -> tuple[str, str, list[str], list[list[float]]] | None:
    """(names keyword, targets keyword, their defaults) when run() takes a list of object names and a list of
    targets of the same length, each target an [x, y] or [x, y, z] of numbers."""
    found = sequence_lists(_params(skill), min_len=2, bools=True)
    if found is None or len(found[0][1]) != len(found[1][1]):
        return None
    (names_kw, names), (targets_kw, targets) = found
    return names_kw, targets_kw, list(names), [list(t) for t in targets]


def cover_all(steps: Sequence[tuple[str, Sequence[float], str]], obs: Obs, skill: Any) -> str | None:
    """One `skills.call(...)` of a learned skill that does every step, or None.

    It does when it was learned on a task that moved several objects, its parameters are the names and the
    targets (`sequence_params`), its defaults are that task's objects with their checked targets (so the skill
    moved each name to the target beside it), and each step's target is one the skill's targets can say: an
    [x, y] default sets an object on the table, an [x, y, z] one sets its centre, so a skill that only ever took
    [x, y] cannot put a cube on another."""
    task = _learned_task(skill)
    seq = sequence_params(skill)
    if task is None or seq is None or len(steps) < 2 or pushed_when_learned(skill):
        return None
    if len({obj for obj, _, _ in steps}) != len(steps):
        return None  # an object moved twice (parked first): the skill was verified moving each object once,
        # and its own check judges every name at the target beside it, so a parked object fails it
    names_kw, targets_kw, names, targets = seq
    checks = _learned_checks(skill) or []
    moved = set(ck.moved_objects(checks))
    if not set(names) <= moved or len(set(names)) != len(names):
        return None
    checked_xy = {str(c["obj"]): list(p[:2]) for c in checks
                  if (p := named_point(c)) is not None and isinstance(c.get("obj"), str)}
    matched = [n for n in names if n in checked_xy]
    if not matched or any(not _close(targets[names.index(n)], checked_xy[n]) for n in matched):
        return None
    dims = {len(t) for t in targets}
    objects = obs.get("objects") or {}
    out: list[list[float]] = []
    for obj, target, act in steps:
        if obj not in objects:
            return None
        on_table = act in ("place", "out_of_the_way") and abs(float(target[2]) - object_height(obs, obj) / 2) < 1e-3
        if dims == {2} and not on_table:
            return None
        flat = dims == {2} or (dims == {2, 3} and on_table)
        out.append([rounded(target[0]), rounded(target[1])] + ([] if flat else [rounded(target[2])]))
    name = SkillInfo.from_any(skill).name
    return (f'skills.call("{name}", {names_kw}={json.dumps([s[0] for s in steps])}, '
            f"{targets_kw}={json.dumps(out)})")


def cover_push(obj: str, target_xy: Sequence[float], skill: Any) -> str | None:
    """A `skills.call(...)` of a learned push for an object too wide to pick, or None: run() takes the object
    and where its centre ends (PUSH_KEYWORDS), and the task it was verified on pushed an object (loop.storing's
    `learned_moves.pushed`), so it is a push whatever its defaults name."""
    if not pushed_when_learned(skill) or not set(PUSH_KEYWORDS) <= set(_params(skill)):
        return None
    name, target = PUSH_KEYWORDS
    return (f'skills.call("{SkillInfo.from_any(skill).name}", {name}={json.dumps(obj)}, '
            f"{target}={json.dumps([rounded(v) for v in list(target_xy)[:2]])})")


def cover_turn(obj: str, angle: float, skill: Any) -> str | None:
    """A `skills.call(...)` of a learned turn, or None: run() takes the object and the angle (TURN_KEYWORDS),
    and the task it was verified on asked a yaw of the object its default names (a predicate with `turn`)."""
    params = _params(skill)
    if not set(TURN_KEYWORDS) <= set(params) or pushed_when_learned(skill):
        return None
    turned = params[TURN_KEYWORDS[0]]
    if not any(hasattr(c.predicate, "turn") and c.get("obj") == turned for c in _learned_checks(skill) or []):
        return None
    name, by = TURN_KEYWORDS
    return f'skills.call("{SkillInfo.from_any(skill).name}", {name}={json.dumps(obj)}, {by}={angle:g})'


def _swapped(value: Any, a: str, b: str) -> Any:
    """`value` with the names `a` and `b` exchanged wherever they appear (in lists and mappings too)."""
    if isinstance(value, str):
        return b if value == a else a if value == b else value
    if isinstance(value, list):
        return [_swapped(v, a, b) for v in value]
    if isinstance(value, Mapping):
        return {k: _swapped(v, a, b) for k, v in value.items()}
    return value


def _asked(check: Mapping[str, Any]) -> dict[str, Any]:
    """A goal check as asked, without its tolerance: what two tasks must share to be of one kind."""
    return {k: v for k, v in check.items() if k != "tol"}


Asks = tuple[list[dict[str, Any]], list[dict[str, Any]]]
"""A task's goal checks as asked, and those of them failing now (`task_asks`)."""


def task_asks(checks: Sequence[Mapping[str, Any]], obs: Obs) -> Asks | None:
    """(this task's goal checks as asked, those of them that do not hold now), each without its tolerance, for
    `cover_task` to hold every library skill against (read once per task); None when a check does not validate."""
    task = [parse_check(c)[0] for c in checks]
    typed = [c for c in task if c is not None]
    if len(typed) != len(task):
        return None
    goals = [c for c in typed if c.goal]
    return [_asked(c.to_dict()) for c in goals], [_asked(c.to_dict()) for c in goals if not c.evaluate(obs, obs).passed]


def cover_task(asks: Asks, obj: str, target: Sequence[float], skill: Any) -> str | None:
    """One `skills.call(...)` of a learned skill that does the whole task, its joint moves, pushes and turns
    included, or None. `asks`: the task's goal checks and those failing now (`task_asks`).

    It does when one of its parameters names an object its learned task moved (the one placed: `obj` here, set
    at `target`) and that task's goal checks are this task's with the two names exchanged: every goal check of
    this task that does not hold now is one of them, and each of them is one of this task's goal checks
    (tolerances aside). Its call names `obj` where a default names the learned object, and re-targets each
    position default that is this task's `target` already (a position it cannot map means it does something
    this task does not say); so does each default at the spot the solver computed for the learned object on
    the learned layout (`learned_moves.placed`, kept by the store): that default was the placement's target.
    Why: a composite (open a drawer, put a cube in, close it) was verified doing exactly that; a later task of
    the same kind with another cube is the same call, with no model call to write it again (Voyager's reuse)."""
    learned_checks = _learned_checks(skill)
    if not learned_checks or pushed_when_learned(skill):
        return None
    goals = [c for c in learned_checks if c.goal]
    moved = ck.moved_objects(goals)
    named = [d for d in _params(skill).values() if isinstance(d, str) and d in moved]
    if len(named) != 1:
        return None  # no parameter, or several, name an object the learned task moved: which one is placed?
    renamed = [_asked(_swapped(c.to_dict(), named[0], obj)) for c in goals]
    asked, failing = asks
    if not failing or any(c not in renamed for c in failing) or any(c not in asked for c in renamed):
        return None
    placed = (learned(skill, "learned_moves") or {}).get("placed") or {}
    spot = placed.get(named[0]) if isinstance(placed, Mapping) else None
    args: dict[str, Any] = {}
    for name, default in _params(skill).items():
        if default == named[0]:
            args[name] = obj
        elif is_position(default):
            # this task's target already, or where the solver put the learned object (the same step, re-targeted)
            if not (_close(default, target) or (is_position(spot) and _close(default, spot))):
                return None
            args[name] = [rounded(v) for v in list(target)[:len(default)]]
    if obj not in args.values():
        return None
    body = ", ".join(f"{k}={json.dumps(v)}" for k, v in args.items())
    return f'skills.call("{SkillInfo.from_any(skill).name}", {body})'
