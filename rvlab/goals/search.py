"""The solver's depth-first search over one goal's objects: the order they are decided in, each one's levels
(table, box, on a support, a fixture's inside) and candidate centres, judged by the goal's own checks.

Why its own module: the solver (rvlab.goals.solver) parses a goal, proves it impossible or not, and words the
result; this is the search between, which grew past what one module holds. It reads only the goal's
constraints, never a predicate's name.

API: `Search(goal, obs, movable, kept, budget).run(order, root) -> Placement | None` (raises `Budget` past its
budget); `levels(obj, goal, obs)`.
"""

from __future__ import annotations

from typing import Any, Iterator, Mapping

from rvlab.goals.candidates import (SPREAD, Level, candidates, co_support_spots, open_ended, order_bounds,
                                    relative_xy, span_candidates)
from rvlab.goals.constraints import (Aligned, AtHeight, Constraint, FixedPoint, Inside, Offset, OnTable, Ordered,
                                     Raised, RestsOn)
from rvlab.goals.formation import row_spots
from rvlab.goals.geometry import AXES, CheckError, pushed_only
from rvlab.goals.goal import Goal
from rvlab.goals.predicates_relational import RelativePoint
from rvlab.goals.propagate import spans, spans_of
from rvlab.goals import relax
from rvlab.goals.sequence import Move, order_moves
from rvlab.goals.state import Placement
from rvlab.goals.table import FINGER_CLEARANCE

__all__ = ["Budget", "Search", "levels"]

Obs = Mapping[str, Any]
SAME = 1e-4

def levels(obj: str, goal: Goal, obs: Obs) -> list[Level]:
    """Where `obj` may end: on its named supports, in the box, on the table, or, when only a height is asked of
    it, on any other object as well. An object that can only be pushed (too wide for the open fingers) ends on
    the table or nowhere: no push lifts it onto anything."""
    found = _levels(obj, goal, obs)
    if pushed_only(obs["objects"][obj]):
        return [lv for lv in found if lv[0] == "table"]
    return found


def _levels(obj: str, goal: Goal, obs: Obs) -> list[Level]:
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
            pinned = len(carried.get(o, {})) == 2 or lv[:1] == [("box", ())]
            related = sum(1 for c in goal.constraints if o in c.objects()
                          for p in c.objects() if p != o and p in decided)
            return (ready, pinned, related, bool(carried.get(o)), not high[o], -movable.index(o))
        best = max(left, key=score)
        out.append(best)
        decided.add(best)
        left.remove(best)
    return out


class Budget(Exception):
    """The search tried `BUDGET` candidates: it stops and names the goal as left to the skill."""


class Search:
    """One goal's depth-first search: the order objects are decided in, each one's levels and constraints, and
    what the candidates need (carried coordinates, order bounds, partners to look ahead to)."""

    def __init__(self, goal: Goal, obs: Obs, movable: list[str], kept: set[str], budget: int,
                 wide: bool = False, spanned: bool = False) -> None:
        self.goal, self.obs = goal, obs
        # spanned (when the passes without found nothing): each table level's candidates are followed by spots
        # inside the spans the relations carried through undecided objects leave (rvlab.goals.propagate)
        self.spanned = spanned
        # widened (`wide`, when the search as written found nothing): a written point is its tolerance's disc,
        # an object no check names that stands where a target goes is set aside, and a fixture no check names
        # keeps only its body free (its joint stays, so where a drawer would slide is table like any other)
        named = {v for c in goal.checks for v in _strings(c.values())}
        self.still = [f for f in obs.get("articulated") or {} if f not in named] if wide else None
        self.plan = [(p, p.tightened(c), set(inv)) for p, c, inv in zip(goal.preds, goal.checks, goal.involved)]
        static = {o for o in obs["objects"] if o not in movable}
        self.movable = set(movable)
        self.free = {o for o in static if o not in kept}  # no check names or keeps them: they may carry others
        self.levels = {o: levels(o, goal, obs) for o in movable}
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
        for level in self.levels.get(obj) or levels(obj, self.goal, self.obs):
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
            yield from self._place(obj, level, place, waiting, carry, chain[-2] if len(chain) > 1 else None)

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
               carry: dict[str, float], above: str | None = None) -> Iterator[Placement]:
        """Every judged spot for `obj` at `level`; `above`: the object `obj` is decided to carry (its support
        recruited for it), which the spans know it will carry."""
        fixed = dict(self.carried)
        if carry:
            fixed[obj] = {**self.carried.get(obj, {}), **carry}
        # an object that fixes where undecided others go (a row's first) gets more and wider-spread spots, so a
        # formation that does not fit beside one spot is tried elsewhere on the table
        ahead = len(self.formation.get(obj, set()) - place.decided.keys())
        spots = candidates(obj, level, self._resolved(obj, place), place, fixed, waiting, self.box_count, self.bounds,
                           k=4 + 2 * ahead, spread=SPREAD + 0.03 * ahead, still=self.still)
        if level[0] == "table" and self.co_supports.get(obj):
            spots = co_support_spots(obj, self.co_supports[obj], place) + spots
        if level[0] == "table" and obj in self.rows and not carry:
            spots = [self.rows[obj]] + spots
        start = self.obs["objects"][obj]["position"]
        aside = self._aside_spots(obj, level, place, fixed, waiting, spots)
        tried = [(sp, []) for sp in spots] + aside
        if self.spanned and level[0] == "table" and not carry:
            tried += [(sp, []) for sp in self._span_spots(obj, place, fixed, waiting, [t[0] for t in tried],
                                                          4 + 2 * ahead, SPREAD + 0.03 * ahead, above)]
        for spot, blockers in tried:
            if carry and any(abs(spot[AXES[a]] - v) > SAME for a, v in carry.items()):
                continue
            self.nodes += 1
            if self.nodes > self.budget:
                raise Budget()
            nxt = place.copy()
            nxt.decided[obj] = spot
            if any(abs(a - b) > SAME for a, b in zip(spot, start)):
                nxt.moved.add(obj)
            nxt.level[obj] = level
            if blockers and not self._set_aside(blockers, nxt, waiting):
                continue
            if self._physical(obj, level, nxt) and self._judged(obj, nxt, final=False) and \
                    all(open_ended(p, self.cons[p], nxt, fixed, self.bounds) for p in self.partners[obj]
                        if p not in nxt.decided) and self._possible(nxt):
                yield nxt

    def _possible(self, place: Placement) -> bool:
        """Propagating only: does the goal's sound relaxation (rvlab.goals.relax) still have a solution with the
        objects decided so far where they are? A branch it proves dead (an object decided on the table that
        another must end below) is dropped at once, rather than after every level of the objects after it."""
        if not self.spanned:
            return True
        undecided = {o for o in self.movable if o not in place.decided}
        return relax.conflicts(self.goal.constraints, place.observation(), undecided, self.obs) is None

    def _span_spots(self, obj: str, place: Placement, fixed: Mapping[str, Any], waiting: list[str],
                    known: list[list[float]], k: int, spread: float, above: str | None) -> list[list[float]]:
        """Table spots for `obj` inside the spans the goal's relations, carried through the undecided objects,
        leave it (rvlab.goals.propagate), other than `known`. Carrying `above`, it shares that one's centre."""
        cons = list(self.goal.constraints)
        if above is not None:
            cons.append(RestsOn(-1, above, (obj,), 0.0))
        found = spans(cons, place, [o for o in self.movable if o not in place.decided], self.still is not None)
        boxes = spans_of(found, obj)
        if not boxes:
            return []
        out = span_candidates(obj, self._resolved(obj, place), place, fixed, waiting, boxes, self.bounds, k,
                              spread, self.still)
        return [sp for sp in out if not any(all(abs(a - b) < SAME for a, b in zip(sp, q)) for q in known)]

    def _aside_spots(self, obj: str, level: Level, place: Placement, fixed: Mapping[str, Any], waiting: list[str],
                     spots: list[list[float]]) -> list[tuple[list[float], list[str]]]:
        """Widened only: table spots for `obj` that objects no check names (nor keeps, nor anything rests on, not
        moved yet) stand in the way of, each with those objects, to be set aside first. Tried after every spot
        that needs no such move."""
        if self.still is None or level[0] != "table":
            return []
        free = [o for o in sorted(self.free) if o in place.decided and o not in place.moved
                and not place.something_on(o)]
        if not free:
            return []
        bare = place.copy()
        for o in free:
            del bare.decided[o]
        found = candidates(obj, level, self._resolved(obj, place), bare, fixed, waiting, self.box_count, self.bounds,
                           k=4, still=self.still)
        half = place.half(obj)
        out = []
        for spot in found:
            if any(all(abs(a - b) < SAME for a, b in zip(spot, q)) for q in spots):
                continue
            near = [o for o in free if abs(place.decided[o][0] - spot[0]) < place.half(o)[0] + half[0] + FINGER_CLEARANCE[0]
                    and abs(place.decided[o][1] - spot[1]) < place.half(o)[1] + half[1] + FINGER_CLEARANCE[1]]
            if near:
                out.append((spot, near))
        return out

    def _set_aside(self, blockers: list[str], place: Placement, waiting: list[str]) -> bool:
        """Set each of `blockers` down at the free table spot nearest where it stands, clear of everything decided
        (the target it makes way for included) by the fingers' room: a parking move that is its final place."""
        for b in blockers:
            spots = candidates(b, ("table", ()), [], place, {}, waiting, 0, None, k=1, still=self.still)
            if not spots:
                return False
            place.decided[b] = spots[0]
            place.moved.add(b)
            place.level[b] = ("table", ())
            place.aside.add(b)
            if not self._physical(b, ("table", ()), place):
                return False
        return True


def _strings(values: Any) -> Iterator[str]:
    """Every name a check's argument values hold (strings, and strings in lists)."""
    for v in values:
        if isinstance(v, str):
            yield v
        elif isinstance(v, (list, tuple)):
            yield from _strings(v)

