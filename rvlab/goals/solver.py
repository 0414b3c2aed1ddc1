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

A goal the search cannot place within its budget is named as left to the skill, never claimed impossible.

API: `solve(checks, observation) -> Solution` (checks as dicts; normalised here); `conflict(checks, observation)
-> Conflict | None`, the relaxation's proof alone (cheap), for validation to refuse an impossible goal where a
task enters.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Iterator, Mapping, Sequence

from rvlab.goals import relax
from rvlab.goals.candidates import (SPREAD, Level, candidates, co_support_spots, open_ended, order_bounds,
                                    relative_xy)
from rvlab.goals.formation import row_spots
from rvlab.goals.constraints import (Aligned, AtHeight, Constraint, FixedPoint, Inside, Kept, LeftToSkill, Offset,
                                     OnTable, Ordered, Raised, RestsOn)
from rvlab.goals.geometry import AXES, CheckError
from rvlab.goals.observe import moved_to
from rvlab.goals.predicates import REGISTRY, GoalPredicate, normalize
from rvlab.goals.predicates_articulated import pose_conflict
from rvlab.goals.predicates_relational import RelativePoint
from rvlab.goals.sequence import Move, order_moves
from rvlab.goals.skill_part import SkillPart, opened, split
from rvlab.goals.state import Placement

__all__ = ["Conflict", "Goal", "Move", "Solution", "conflict", "solve"]

Obs = Mapping[str, Any]
BUDGET = 600  # candidates tried before the search gives up (left to the skill)
SAME = 1e-4


@dataclass
class Goal:
    """A goal's checks parsed once: normalised, their predicates, constraints and the objects involved."""
    checks: list[dict[str, Any]]
    preds: list[GoalPredicate]
    constraints: list[Constraint]
    involved: list[list[str]]
    problems: list[str]
    skill: frozenset[int] = frozenset()  # checks the skill achieves: not judged on the predicted state
    inside: Mapping[str, str] = field(default_factory=dict)  # object -> the fixture it is set down inside

    @classmethod
    def parse(cls, checks: Sequence[Mapping[str, Any]], obs: Obs) -> "Goal":
        out, preds, cons, involved, problems = [], [], [], [], []
        names = list(obs.get("objects") or {}) + (["box"] if obs.get("box") else [])
        for i, raw in enumerate(checks):
            c, ps = normalize(raw, names)
            problems += [f"checks[{i}]: {p}" for p in ps]
            if ps:
                continue
            pred = REGISTRY[c["check"]]
            out.append(c)
            preds.append(pred)
            cons += pred.constraints(c, obs, len(out) - 1)
            involved.append(pred.involved(c, obs))
        return cls(out, preds, cons, involved, problems)

    def describe(self, index: int) -> str:
        c = self.checks[index]
        return f"{c['check']}({', '.join(f'{k}={v}' for k, v in c.items() if k != 'check')})"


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


def _levels(obj: str, goal: Goal, obs: Obs) -> list[Level]:
    """Where `obj` may end: on its named supports, in the box, on the table, or, when only a height is asked of
    it, on any other object as well."""
    if obj in goal.inside:
        return [("inside", (goal.inside[obj],))]
    cons = [c for c in goal.constraints if obj in c.objects()]
    supports = tuple(dict.fromkeys(s for c in cons if isinstance(c, RestsOn) and c.obj == obj for s in c.supports))
    if supports:
        return [("on", supports)]
    asked: list[Level] = []
    if any(isinstance(c, Inside) and c.obj == obj for c in cons):
        asked.append(("box", ()))
    if any(isinstance(c, OnTable) and c.obj == obj for c in cons):
        asked.append(("table", ()))
    if asked:
        return asked
    # an object its checks relate it to is tried first (an order on z asks for "above that one"), then a flat top
    # before a round one
    related = {p for c in cons for p in c.objects() if p != obj}
    others: list[Level] = [("on", (o,)) for o in sorted((o for o in obs["objects"] if o != obj),
                                                        key=lambda o: (o not in related,
                                                                       obs["objects"][o].get("shape") != "box"))]
    return [("table", ())] + ([("box", ())] if obs.get("box") else []) + others


def _carried(goal: Goal, obs: Obs, movable: set[str]) -> dict[str, dict[str, float]]:
    """Coordinates fixed for objects with no fixed point of their own, carried along equalities: resting on a
    single support shares x and y, an aligned row shares the coordinate across it."""
    links: list[tuple[str, str, str]] = []
    for c in goal.constraints:
        if isinstance(c, RestsOn) and len(c.supports) == 1:
            links += [(c.obj, c.supports[0], a) for a in "xy"]
        elif isinstance(c, Aligned):
            across = "xy"[1 - AXES[c.axis]]
            links += [(p, q, across) for p, q in zip(c.objs, c.objs[1:])]
    known: dict[str, dict[str, float]] = {}
    for c in goal.constraints:
        if isinstance(c, FixedPoint):
            known.setdefault(c.obj, {}).update(x=c.x, y=c.y)
    for o in obs["objects"]:
        if o not in movable:
            known.setdefault(o, {}).update(x=obs["objects"][o]["position"][0], y=obs["objects"][o]["position"][1])
    changed = True
    while changed:
        changed = False
        for a, b, axis in links:
            for p, q in ((a, b), (b, a)):
                if axis in known.get(p, {}) and axis not in known.get(q, {}) and q in movable:
                    known.setdefault(q, {})[axis] = known[p][axis]
                    changed = True
    return {o: v for o, v in known.items() if o in movable}


def _needs_height(o: str, goal: Goal, obs: Obs) -> bool:
    """Is `o` asked to end above the table (a height, a lift, higher than another)?"""
    half = obs["objects"][o]["size"][2] / 2
    for c in goal.constraints:
        if isinstance(c, (AtHeight, FixedPoint)) and c.obj == o and c.z is not None and abs(c.z - half) > c.tol / 2:
            return True
        if (isinstance(c, Raised) and c.obj == o) or (isinstance(c, Ordered) and c.axis == "z" and c.b == o):
            return True
    return False


def _order(movable: list[str], goal: Goal, levels: Mapping[str, list[Level]], carried: Mapping[str, Any],
           static: set[str], obs: Obs) -> list[str]:
    """Decide named supports first, then the objects whose spot is fixed, then the most related. An object asked
    to end high is not put off: deciding it early lets it recruit its support (an undecided object, set down
    under it), where deciding the support first would have put it anywhere."""
    decided, left, out = set(static), list(movable), []
    high = {o: _needs_height(o, goal, obs) for o in movable}
    while left:
        def score(o: str) -> tuple:
            lv = levels[o]
            ready = not (len(lv) == 1 and lv[0][0] == "on" and any(s not in decided for s in lv[0][1])) and \
                (len(carried.get(o, {})) == 2 or
                 all(q in decided for c in goal.constraints if isinstance(c, RelativePoint) and c.obj == o
                     for q in c.refs))  # a point relative to objects that move: after them, unless fixed itself
            pinned = len(carried.get(o, {})) == 2 or lv[0][0] == "box"
            related = sum(1 for c in goal.constraints if o in c.objects()
                          for p in c.objects() if p != o and p in decided)
            return (ready, pinned, related, bool(carried.get(o)), not high[o], -movable.index(o))
        best = max(left, key=score)
        out.append(best)
        decided.add(best)
        left.remove(best)
    return out


class _Budget(Exception):
    """The search tried `BUDGET` candidates: it stops and names the goal as left to the skill."""


class _Search:
    """One goal's depth-first search: the order objects are decided in, each one's levels and constraints, and
    what the candidates need (carried coordinates, order bounds, partners to look ahead to)."""

    def __init__(self, goal: Goal, obs: Obs, movable: list[str], kept: set[str], budget: int) -> None:
        self.goal, self.obs = goal, obs
        self.plan = [(p, p.tightened(c), set(inv)) for p, c, inv in zip(goal.preds, goal.checks, goal.involved)]
        static = {o for o in obs["objects"] if o not in movable}
        self.movable = set(movable)
        self.free = {o for o in static if o not in kept}  # no check names or keeps them: they may carry others
        self.levels = {o: _levels(o, goal, obs) for o in movable}
        self.carried = _carried(goal, obs, set(movable))
        self.order = _order(movable, goal, self.levels, self.carried, static, obs)
        self.cons = {o: [c for c in goal.constraints if o in c.objects()] for o in obs["objects"]}
        self.box_count = sum(1 for o in movable if self.levels[o] == [("box", ())])
        self.co_supports = {o: [s for c in goal.constraints if isinstance(c, RestsOn) and o in c.supports
                                for s in c.supports if s != o] for o in movable}
        self.budget, self.nodes, self.deepest = budget, 0, -1
        self.order_all = list(self.order) + sorted(self.free)
        # the moves go in the order the checks name the objects (the way a person lists the steps), any support
        # recruited from the free objects after them; order_moves puts supports first and parks where blocked
        self.mentioned = list(movable) + sorted(self.free)
        self.formation = {o: {p for c in self.cons[o] if isinstance(c, (Offset, Aligned)) for p in c.objects()
                              if p != o and p in self.movable} for o in obs["objects"]}
        self.moves: list[Move] = []
        self.root = Placement(obs, {o: [float(v) for v in obs["objects"][o]["position"]] for o in static})
        self.bounds = order_bounds(goal.constraints, self.root, movable)
        self.rows = row_spots(goal.constraints, obs, movable)  # free rows' spots: tried first (rvlab.goals.formation)
        self.partners = {o: sorted({p for c in self.cons[o] for p in c.objects() if p != o and p in self.movable
                                    and all(lv[0] == "table" for lv in self.levels[p][:1])})
                         for o in obs["objects"]}

    def _judged(self, obj: str, place: Placement, final: bool) -> bool:
        post = place.observation()
        for index, ((pred, tight, inv), real) in enumerate(zip(self.plan, self.goal.checks)):
            if (obj not in inv and not final) or index in self.goal.skill:
                continue
            if not inv <= place.decided.keys():
                continue
            try:
                if not type(pred).measure(tight, self.obs, post)[0]:
                    return False
                if final and not type(pred).measure(dict(real), self.obs, post)[0]:
                    return False
            except (CheckError, KeyError, IndexError, ValueError, TypeError):
                return False
        return True

    def _physical(self, obj: str, level: Level, place: Placement) -> bool:
        """Bodies do not intersect, and a support carries one object."""
        kind, supports = level
        objects = place.start["objects"]
        (mx, my), mp, mh = place.half(obj), place.decided[obj], objects[obj]["size"][2]
        for other, qp in place.decided.items():
            if other == obj:
                continue
            qx, qy = place.half(other)
            if abs(qp[0] - mp[0]) < qx + mx - 1e-4 and abs(qp[1] - mp[1]) < qy + my - 1e-4 and \
                    abs(qp[2] - mp[2]) < (objects[other]["size"][2] + mh) / 2 - 1e-4:
                return False
        if kind == "on":
            return not any(place.something_on(s, besides=obj) for s in supports)
        return True

    def run(self, remaining: list[str], place: Placement) -> Placement | None:
        """Decide `remaining` in order over `place`, backtracking; the first placement meeting every check whose
        moves can be put in a safe order."""
        if not remaining:
            if not self._judged("", place, final=True):
                return None
            self.moves, unsafe = order_moves(place, [o for o in self.mentioned if o in place.moved])
            return None if unsafe else place
        self.deepest = max(self.deepest, len(self.order) - len(remaining))
        obj, waiting = remaining[0], remaining[1:]
        for nxt in self._decide(obj, place, waiting, {}, (obj,)):
            found = self.run([r for r in waiting if r not in nxt.decided], nxt)
            if found is not None:
                return found
        return None

    def _recruitable(self, support: str, place: Placement) -> bool:
        """May the search decide `support` now, to carry what rests on it: a movable object not decided yet, or
        one no check names (nor keeps) that has not moved."""
        if support in self.movable:
            return support not in place.decided
        return support in self.free and support not in place.moved and not place.something_on(support)

    def _decide(self, obj: str, place: Placement, waiting: list[str], carry: dict[str, float],
                chain: tuple[str, ...]) -> Iterator[Placement]:
        """Every judged way of deciding `obj` (and, for a level on an undecided support, the support under it
        first, with the coordinates `obj` is held to carried down to it). `chain`: the objects being decided
        above it, which cannot be under it."""
        for level in self.levels.get(obj) or _levels(obj, self.goal, self.obs):
            kind, supports = level
            if any(s in chain for s in supports):
                continue
            if kind == "on" and len(supports) == 1 and self._recruitable(supports[0], place) and len(chain) < 3:
                below = {**self.carried.get(obj, {}), **carry}
                for fixed in self._held(obj):
                    below.update(fixed)
                for under in self._decide(supports[0], place, waiting, below, chain + (supports[0],)):
                    yield from self._place(obj, level, under, waiting, carry)
                if supports[0] in self.movable:
                    continue
            yield from self._place(obj, level, place, waiting, carry)

    def _resolved(self, obj: str, place: Placement) -> list[Constraint]:
        """`obj`'s constraints with each point relative to objects decided by now made a fixed point: the
        check's predicate declares it again on the state with its references where they were decided (their
        direction from the robot and their footprints as set down, `obj`'s too), so the point is the one it
        judges."""
        cons = self.cons.get(obj, [])
        if not any(isinstance(c, RelativePoint) for c in cons):
            return cons
        out: list[Constraint] = []
        for c in cons:
            if isinstance(c, RelativePoint) and c.obj == obj and all(q in place.decided for q in c.refs):
                again = self._declared(c, place, obj, None)
                if again is not None:
                    x, y = relative_xy(again, {q: place.decided[q] for q in c.refs})
                    out.append(FixedPoint(c.source, obj, x, y, None, c.tol))
                    continue
            elif isinstance(c, RelativePoint) and c.refs == (obj,) and c.obj in place.decided:
                # the other way round: the object is placed (a spot the checks fix), its one reference follows
                p, guess = place.decided[c.obj], None
                for _ in range(2):  # the step may depend on where the reference is (towards the robot)
                    again = self._declared(c, place, obj, guess)
                    if again is None:
                        break
                    guess = [p[0] - again.dx, p[1] - again.dy]
                if guess is not None:
                    out.append(FixedPoint(c.source, obj, guess[0], guess[1], None, c.tol))
                    continue
            out.append(c)
        return out

    def _declared(self, c: RelativePoint, place: Placement, obj: str, at: list[float] | None) -> RelativePoint | None:
        """The check's relative point declared again on the state decided so far, `obj` set down square to the
        axes (at `at`, when given)."""
        post = place.observation()
        o = {**post["objects"][obj], "yaw": 0.0}
        if at is not None:
            o["position"] = [at[0], at[1], o["position"][2]]
        post["objects"] = {**post["objects"], obj: o}
        again = [d for d in self.goal.preds[c.source].constraints(self.goal.checks[c.source], post, c.source)
                 if isinstance(d, RelativePoint)]
        return again[0] if again else None

    def _held(self, obj: str) -> list[dict[str, float]]:
        return [{"x": c.x, "y": c.y} for c in self.cons.get(obj, []) if isinstance(c, FixedPoint) and c.obj == obj]

    def _place(self, obj: str, level: Level, place: Placement, waiting: list[str],
               carry: dict[str, float]) -> Iterator[Placement]:
        fixed = dict(self.carried)
        if carry:
            fixed[obj] = {**self.carried.get(obj, {}), **carry}
        # an object that fixes where undecided others go (a row's first) gets more and wider-spread spots, so a
        # formation that does not fit beside one spot is tried elsewhere on the table
        ahead = len(self.formation.get(obj, set()) - place.decided.keys())
        spots = candidates(obj, level, self._resolved(obj, place), place, fixed, waiting, self.box_count, self.bounds,
                           k=4 + 2 * ahead, spread=SPREAD + 0.03 * ahead)
        if level[0] == "table" and self.co_supports.get(obj):
            spots = co_support_spots(obj, self.co_supports[obj], place) + spots
        if level[0] == "table" and obj in self.rows and not carry:
            spots = [self.rows[obj]] + spots
        start = self.obs["objects"][obj]["position"]
        for spot in spots:
            if carry and any(abs(spot[AXES[a]] - v) > SAME for a, v in carry.items()):
                continue
            self.nodes += 1
            if self.nodes > self.budget:
                raise _Budget()
            nxt = place.copy()
            nxt.decided[obj] = spot
            if any(abs(a - b) > SAME for a, b in zip(spot, start)):
                nxt.moved.add(obj)
            nxt.level[obj] = level
            if self._physical(obj, level, nxt) and self._judged(obj, nxt, final=False) and \
                    all(open_ended(p, self.cons[p], nxt, fixed, self.bounds) for p in self.partners[obj]
                        if p not in nxt.decided):
                yield nxt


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
    search = _Search(goal, obs, movable, kept, budget)
    try:
        found = search.run(list(search.order), search.root)
    except _Budget:
        found = None
    if found is None:
        stuck = search.order[max(search.deepest, 0)] if search.order else ""
        left = [k for k, inv in enumerate(goal.involved) if stuck in inv and k not in goal.skill] or \
            [k for k in range(len(goal.checks)) if k not in goal.skill]
        skill = [] if part is None else part.left
        return Solution("left_to_skill", left=sorted(set(left) | set(skill)),
                        notes=[f"no reachable placement for {stuck} meets {goal.describe(k)}: left to the skill"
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
