"""One solver over the predicates' declared constraints: per-object targets, ordered moves, and the predicted
final state the goal's checks are judged on.

Why one solver: the decomposition grew a rule per combination of checks it met on a suite, and a combination
it had not met got no sub-goal. Here no rule knows a predicate or a combination: the checks become
constraints (rvlab.goals.constraints, declared by rvlab.goals.predicates), and

1. a sound relaxation (rvlab.goals.relax) proves the goal impossible when it is, naming the checks in conflict;
2. every object a check names and none keeps is a variable; the rest stay where they are;
3. a fixed coordinate travels along equalities (resting on one support, aligned) to the objects they tie;
4. objects are decided in dependency order (named supports first, then the most anchored and most related),
   each over its levels (table, box, on a support: a decided one, or one decided there and then, under it) and
   its candidate centres (rvlab.goals.candidates: fixed by what is decided, bounded by orders, free
   coordinates on free reachable table spots keeping the fingers' clearance);
5. each candidate is judged by the goal's own checks that can be judged by then, with margins
   (`GoalPredicate.tightened`), and the search backtracks;
6. the moves are ordered (rvlab.goals.sequence: supports first, parking when targets block).

Steps 2-6 are the search, rvlab.goals.search; this module parses the goal, proves it impossible or not, and
says the result.

A goal the search cannot place within its budget is named as left to the skill, never claimed impossible.

API: `solve(checks, observation) -> Solution` (checks as dicts; normalised here); `conflict(checks, observation)
-> Conflict | None`, the relaxation's proof alone (cheap), for validation to refuse an impossible goal where a
task enters.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

from rvlab.goals import relax
from rvlab.goals.candidates import relative_xy
from rvlab.goals.constraints import Constraint, FixedPoint, Kept, LeftToSkill
from rvlab.goals.goal import Goal
from rvlab.goals.observe import moved_to
from rvlab.goals.predicates_articulated import pose_conflict
from rvlab.goals.predicates_relational import RelativePoint
from rvlab.goals.search import Budget, Search
from rvlab.goals.sequence import Move
from rvlab.goals.skill_part import SkillPart, opened, split

__all__ = ["Conflict", "Goal", "Move", "Solution", "conflict", "solve"]

Obs = Mapping[str, Any]
BUDGET = 600  # candidates tried before the search gives up (left to the skill)
SAME = 1e-4


@dataclass
class Solution:
    """What the solver says about a goal: solved (targets, ordered moves, the predicted final state), partial
    (solved but for the checks in `left`, a joint, a yaw or an inside's state, that only the skill achieves),
    unsatisfiable (the checks in conflict), left to the skill (the checks it could not place), or invalid."""
    status: str  # solved | partial | unsatisfiable | left_to_skill | invalid
    targets: dict[str, list[float]] = field(default_factory=dict)  # every moved object's final centre
    moves: list[Move] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    conflicts: list[int] = field(default_factory=list)  # checks that cannot hold together (unsatisfiable)
    left: list[int] = field(default_factory=list)  # checks left to the skill
    predicted: dict[str, Any] | None = None  # the start with every moved object at its target

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "targets": self.targets, "moves": [m.to_dict() for m in self.moves],
                "notes": list(self.notes), "conflicts": list(self.conflicts), "left": list(self.left)}


def _movable(goal: Goal, obs: Obs) -> tuple[list[str], set[str]]:
    """(the objects the goal's checks name and none keeps, in first-mention order; the kept ones)."""
    kept = {o for c in goal.constraints if isinstance(c, Kept) for o in c.objs}
    named = [o for k, inv in enumerate(goal.involved) for o in inv if o in obs["objects"] and k not in goal.skill]
    named += [c.obj for c in goal.constraints if isinstance(c, FixedPoint)]  # an interior's spot (skill_part)
    return [o for o in dict.fromkeys(named) if o not in kept], kept


def _proven(goal: Goal, obs: Obs, movable: Sequence[str]) -> list[int] | None:
    """The checks the sound relaxation proves cannot hold together (sorted), or None when it proves nothing."""
    found = relax.conflicts(goal.constraints, obs, set(movable))
    return None if found is None else sorted(found)


@dataclass(frozen=True)
class Conflict:
    """A goal proven impossible: the indices of the checks in conflict (into the checks as given) and one line
    naming them, for a person or a model to drop or change one."""
    checks: tuple[int, ...]
    text: str


def conflict(checks: Sequence[Mapping[str, Any]], obs: Obs) -> Conflict | None:
    """The checks no final state can meet together, proven by the joints' accepted positions
    and the yaws' (`pose_conflict`) and the relaxation alone (no search: it is cheap, so every
    place a task enters can ask). Why: an impossible goal costs every attempt the loop gives it, and the
    model that wrote it can only fix it if told which checks clash. None when the checks do not parse (their
    problems are validation's to name) and whenever nothing is proven: a goal the search might fail to place is
    left to the skill, never refused."""
    goal = Goal.parse(checks, obs)
    if goal.problems:
        return None
    clash = pose_conflict(goal.checks, obs)
    if clash is not None:
        return _conflict(goal, list(clash[0]))
    goal, _ = _placement_part(goal, obs)
    movable = _movable(goal, obs)[0]
    ids = _proven(_fixed_relatives(goal, obs, set(movable)), obs, movable)
    if not ids:  # nothing proven, or a cycle of the scene's own bounds alone: no check to name
        return None
    return _conflict(goal, ids)


def _conflict(goal: Goal, ids: Sequence[int]) -> Conflict:
    which = [f"checks[{k}]" for k in ids]
    described = "; ".join(goal.describe(k) for k in ids)
    if len(which) == 1:
        return Conflict(tuple(ids), f"{which[0]} cannot hold ({described}): no final state meets it; drop or change it")
    names = ", ".join(which[:-1]) + f" and {which[-1]}"
    return Conflict(tuple(ids), f"{names} cannot hold together ({described}): no final state meets them all; "
                                "drop or change one of them")


def solve(checks: Sequence[Mapping[str, Any]], obs: Obs, budget: int = BUDGET) -> Solution:
    goal = Goal.parse(checks, obs)
    if goal.problems:
        return Solution("invalid", notes=goal.problems)
    clash = pose_conflict(goal.checks, obs)
    if clash is not None:
        found, what = clash
        return Solution("unsatisfiable", conflicts=list(found),
                        notes=[f"no {what} meets these checks together: " + "; ".join(goal.describe(k) for k in found)])
    goal, part = _placement_part(goal, obs)
    movable, kept = _movable(goal, obs)
    goal = _fixed_relatives(goal, obs, set(movable))
    ids = _proven(goal, obs, movable)
    if ids is not None:
        return Solution("unsatisfiable", conflicts=ids,
                        notes=["no placement meets these checks together: " +
                               "; ".join(goal.describe(k) for k in ids)])
    search, found = _search(goal, obs, movable, kept, budget)
    if found is None:
        stuck = search.order[max(search.deepest, 0)] if search.order else ""
        left = [k for k, inv in enumerate(goal.involved) if stuck in inv and k not in goal.skill] or \
            [k for k in range(len(goal.checks)) if k not in goal.skill]
        skill = [] if part is None else part.left
        why = f"no reachable placement for {stuck} meets"
        if stuck and not search.levels.get(stuck, [("table", ())]):  # a push never lifts it (search.levels)
            why = f"{stuck} can only be pushed (too wide for the open fingers), so it stays on the table, against"
        return Solution("left_to_skill", left=sorted(set(left) | set(skill)),
                        notes=[f"{why} {goal.describe(k)}: left to the skill"
                               for k in left] + ([] if part is None else part.notes))
    movers = [o for o in search.mentioned if o in found.moved]
    targets = {o: [round(v, 4) + 0.0 for v in found.decided[o]] for o in movers}
    if part is None:
        return Solution("solved", targets=targets, moves=search.moves, predicted=moved_to(obs, targets))
    predicted = moved_to(obs, targets)
    if obs.get("articulated"):
        predicted["articulated"] = opened(obs, part.opened)
    return Solution("partial" if part.left else "solved", targets=targets, moves=search.moves, notes=part.notes,
                    left=part.left, predicted=predicted)


def _search(goal: Goal, obs: Obs, movable: list[str], kept: set[str], budget: int) -> tuple[Search, Any]:
    """The search as the checks are written first (a written point as written, every object where it stands, a
    drawer's travel kept free); only when that finds nothing, widened (rvlab.goals.search): the fewest changes
    to the scene a goal needs, and goals solved as written keep their targets."""
    for wide, spanned in ((False, False), (True, False), (False, True), (True, True)):
        search = Search(goal, obs, movable, kept, budget, wide, spanned)
        try:
            found = search.run(list(search.order), search.root)
        except Budget:
            found = None
        if found is not None:
            return search, found
    return search, None


def _fixed_relatives(goal: Goal, obs: Obs, movable: set[str]) -> Goal:
    """The goal with each point relative to objects that all stay where they are made the fixed point it is
    (the relaxation and the search's fixed coordinates know those); a point relative to an object that moves
    stays relative, and the search resolves it once its references are decided."""
    if not any(isinstance(c, RelativePoint) for c in goal.constraints):
        return goal
    at = {o: v["position"] for o, v in obs["objects"].items()}
    if obs.get("box"):
        at.setdefault("box", obs["box"]["position"])
    out: list[Constraint] = []
    for c in goal.constraints:
        if isinstance(c, RelativePoint) and not any(q in movable for q in c.refs):
            x, y = relative_xy(c, at)
            out.append(FixedPoint(c.source, c.obj, x, y, None, c.tol))
        else:
            out.append(c)
    return replace(goal, constraints=out)


def _placement_part(goal: Goal, obs: Obs) -> tuple[Goal, SkillPart | None]:
    """The goal with the skill's checks replaced by what they say about centres (rvlab.goals.skill_part), and
    that split; the goal itself and None when it has no check left to the skill."""
    if not any(isinstance(c, LeftToSkill) for c in goal.constraints):
        return goal, None
    part = split(goal.checks, goal.constraints, goal.involved, goal.describe, obs)
    return replace(goal, constraints=part.constraints, skill=frozenset(part.left), inside=part.inside), part
