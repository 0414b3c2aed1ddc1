"""Random valid goals on random seeded layouts of every scene: the proof that the solver is general.

Why generated: goals found on the suites stopped being held out once rules were added for them. A drawn goal
is built from a witness: a random final state that the seed skill can reach (objects set down on free table
spots with the fingers' clearance, beside another object at a distance along an axis, on top of another, in the
box), from which checks true in that state are drawn (every predicate of the registry, relations between the
moved objects and the kept ones). So a witness goal is satisfiable by construction, and the solver declaring it
impossible is a bug. A share of draws adds one check drawn blind (a spot, an order, a distance, a height), which
may contradict the others: those test the other half, that impossibility is found and is real.

API: `draw_goal(rng) -> DrawnGoal` (scene, seed, observation, checks, witness or None); `draw_fixture_goal` adds
checks only a skill achieves; `rvlab.goals.generate_push.draw_push_goal` pushes an object too wide to grasp;
`rvlab.goals.generate_start_places.draw_start_place_goal` swaps objects or puts one where another was.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Any

from rvlab.goals.candidates import box_slots
from rvlab.goals.geometry import CheckError, pushed_only
from rvlab.goals.goal import known_objects
from rvlab.goals.observe import moved_to, seeded_observation
from rvlab.goals.plausible import unsupported
from rvlab.goals.predicates import REGISTRY, normalize
from rvlab.goals.predicates_relational import DIRECTIONS, target_xy
from rvlab.goals.state import Placement, footprint
from rvlab.goals.table import BOX_WALL, FINGER_CLEARANCE, WORKSPACE_X, WORKSPACE_Y, fixture_footprints

__all__ = ["FIXTURE_SCENES", "SCENES", "DrawnGoal", "clear_spot", "draw_fixture_goal", "draw_goal"]

SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")
MARGIN = 0.05  # kept from the workspace's edge by witness spots
TIGHT_GAP = 0.015  # between neighbours side by side along x (the box's spots have it too)
ROW_SHARE = 0.2  # of the draws with three or more movers: the first ones set in a row first


@dataclass
class DrawnGoal:
    scene: str
    seed: int
    observation: dict[str, Any]
    checks: list[dict[str, Any]]
    witness: dict[str, list[float]] | None  # a final state meeting every check; None when one was drawn blind
    movers: list[str] = field(default_factory=list)  # the objects the witness moves

    def to_dict(self) -> dict[str, Any]:
        return {"scene": self.scene, "seed": self.seed, "checks": self.checks, "witness": self.witness,
                "movers": self.movers}


def _clear(place: Placement, obj: str, x: float, y: float, tight: str = "") -> bool:
    """Is (x, y) a spot the seed skill can set `obj` down at: in the reachable table, clear of the box, the
    fixtures (a drawer's travel included) and every decided object by the fingers' clearance (of `tight` only
    by a gap along x, where the fingers do not reach: they close along y)."""
    o = place.start["objects"][obj]
    hx, hy = o["size"][0] / 2, o["size"][1] / 2
    if not (WORKSPACE_X[0] + MARGIN <= x <= WORKSPACE_X[1] - MARGIN and
            WORKSPACE_Y[0] + MARGIN <= y <= WORKSPACE_Y[1] - MARGIN):
        return False
    cx, cy = FINGER_CLEARANCE
    rects = [(place.obj(n)["position"], footprint(place.obj(n)), n == tight) for n in place.decided if n != obj]
    box = place.start.get("box")
    if box:
        rects.append((box["position"], (box["size"][0] / 2 + BOX_WALL, box["size"][1] / 2 + BOX_WALL), False))
    rects += [((r.x, r.y), (r.hx, r.hy), False) for r in fixture_footprints(place.start)]
    return all(abs(x - p[0]) >= h[0] + hx + (TIGHT_GAP if t else cx + 0.002) or
               abs(y - p[1]) >= h[1] + hy + cy + 0.002 for p, h, t in rects)


clear_spot = _clear
"""Is (x, y) a spot the seed skill can set `obj` down at, given the decided objects (for the other generators)."""


def _set(place: Placement, obj: str, centre: list[float], level: tuple[str, tuple[str, ...]]) -> None:
    place.decided[obj] = [round(v, 4) + 0.0 for v in centre]
    place.moved.add(obj)
    place.level[obj] = level


def _witness_move(rng: random.Random, place: Placement, obj: str, relations: list[tuple]) -> bool:
    """Set `obj` somewhere reachable: a free spot, beside a decided object, on one, or in the box."""
    o = place.start["objects"][obj]
    h = o["size"][2]
    kinds = ["free", "beside", "beside", "on", "relation"] + (["box"] if place.start.get("box") else [])
    if pushed_only(o):  # a push never lifts it: it ends on the table
        kinds = [k for k in kinds if k not in ("on", "box")]
    for _ in range(30):
        kind = rng.choice(kinds)
        if kind == "free":
            x, y = rng.uniform(*WORKSPACE_X), rng.uniform(*WORKSPACE_Y)
            x, y = round(x, 2), round(y, 2)
            if _clear(place, obj, x, y):
                _set(place, obj, [x, y, h / 2], ("table", ()))
                relations.append(("free", obj))
                return True
        elif kind == "beside":
            partner = rng.choice([p for p in place.decided if place.level.get(p, ("table", ()))[0] == "table"
                                  and abs(place.decided[p][2] - place.start["objects"][p]["size"][2] / 2) < 1e-3]
                                 or [None])
            if partner is None:
                continue
            axis = rng.choice("xy")
            i = "xy".index(axis)
            q = place.obj(partner)
            tight = axis == "x" and rng.random() < 0.25  # side by side along x, as a formation's spots are
            least = o["size"][i] / 2 + footprint(q)[i] + (TIGHT_GAP if tight else FINGER_CLEARANCE[i] + 0.005)
            d = round(least + (0.0 if tight else rng.choice([0.0, 0.01, 0.02, 0.04, 0.06])), 3)
            sign = rng.choice((1.0, -1.0))
            c = [q["position"][0], q["position"][1]]
            c[i] += sign * d
            if rng.random() < 0.3 and not tight:
                c[1 - i] += round(rng.uniform(-0.04, 0.04), 3)
            if _clear(place, obj, c[0], c[1], tight=partner if tight else ""):
                _set(place, obj, [c[0], c[1], h / 2], ("table", ()))
                relations.append(("beside", obj, partner, axis, d, abs(c[1 - i] - q["position"][1 - i]) < 1e-6))
                return True
        elif kind == "relation":
            raw = _relational(rng, place, obj)
            check, problems = normalize(raw, list(place.start["objects"])) if raw else (None, ["none"])
            if problems:
                continue
            # the point from where its references end (decided by now; obj set down square), as it is judged
            post = place.observation()
            post["objects"] = {**post["objects"], obj: {**post["objects"][obj], "yaw": 0.0}}
            try:
                tx, ty = target_xy(check, post, place.start)
            except CheckError:
                continue
            x, y = round(tx, 4), round(ty, 4)
            if _clear(place, obj, x, y):
                _set(place, obj, [x, y, h / 2], ("table", ()))
                relations.append(("relation", check))
                return True
        elif kind == "on":
            bases = [p for p in place.decided if not place.something_on(p) and place.top(p) < 0.12]
            if not bases:
                continue
            base = rng.choice(bases)
            b = place.obj(base)
            _set(place, obj, [b["position"][0], b["position"][1], place.top(base) + h / 2], ("on", (base,)))
            relations.append(("on", obj, base))
            return True
        elif kind == "box":
            taken = [n for n in place.decided if place.level.get(n, ("table", ()))[0] == "box"]
            if len(taken) >= 2:
                continue
            for spot in box_slots(place, obj, 2):
                if all(abs(place.decided[t][0] - spot[0]) > 0.05 or abs(place.decided[t][1] - spot[1]) > 0.05
                       for t in taken):
                    _set(place, obj, spot, ("box", ()))
                    relations.append(("box", obj))
                    return True
    return False


def _relational(rng: random.Random, place: Placement, obj: str) -> dict[str, Any] | None:
    """A relational check that places `obj` from objects decided before it, kept or moved by the same goal (an
    offset from one, or from its own start; halfway or a fraction of the way between two; beside one on a
    side), its point computed from where they end; None when no object is decided."""
    kept = [n for n in place.decided if n != obj]  # moved ones too: a reference the same goal moves
    kind = rng.choice(["offset", "offset", "between", "beside"])
    direction = rng.choice(DIRECTIONS)
    if kind == "offset":
        ref = rng.choice(kept + [None])
        return {"check": "offset", "obj": obj, "d": rng.choice([0.08, 0.1, 0.12, 0.15]), "direction": direction,
                **({"ref": ref} if ref else {})}
    if kind == "between" and len(kept) >= 2:
        a, b = rng.sample(kept, 2)
        return {"check": "between", "obj": obj, "a": a, "b": b, "frac": rng.choice([0.5, 0.5, 0.3, 0.7])}
    if kind == "beside" and kept:
        return {"check": "beside", "obj": obj, "ref": rng.choice(kept), "side": direction}
    return None


def _witness_row(rng: random.Random, place: Placement, objs: list[str], relations: list[tuple]) -> bool:
    """Set `objs` in a straight row along a random axis, neighbours d apart, at a random free anchor."""
    axis = rng.choice("xy")
    i = "xy".index(axis)
    sizes = [place.start["objects"][o]["size"][i] for o in objs]
    d = round(max(sizes) + FINGER_CLEARANCE[i] + 0.005 + rng.choice([0.0, 0.01, 0.03]), 3)
    for _ in range(30):
        anchor = [round(rng.uniform(*WORKSPACE_X), 2), round(rng.uniform(*WORKSPACE_Y), 2)]
        spots = []
        for k, _ in enumerate(objs):
            c = list(anchor)
            c[i] += k * d
            spots.append(c)
        trial = place.copy()
        ok = True
        for o, c in zip(objs, spots):
            if not _clear(trial, o, c[0], c[1]):
                ok = False
                break
            _set(trial, o, [c[0], c[1], place.start["objects"][o]["size"][2] / 2], ("table", ()))
        if ok:
            for o in objs:
                _set(place, o, trial.decided[o], ("table", ()))
            relations.append(("row", list(objs), axis, d))
            return True
    return False


def _true_checks(rng: random.Random, place: Placement, movers: list[str], relations: list[tuple],
                 kept: list[str]) -> list[dict[str, Any]]:
    """Checks that hold in the witness, about the movers and their relations to each other and to the rest."""
    out: list[dict[str, Any]] = []
    pos = place.decided
    for m in movers:
        p = pos[m]
        out.append(rng.choice([{"check": "near_xy", "obj": m, "xy": p[:2]}, {"check": "at", "obj": m, "xyz": p},
                               {"check": "height_of", "obj": m, "z": p[2]}]))
    for rel in relations:
        if rel[0] == "on":
            _, top, base = rel
            out.append({"check": "on_top", "a": top, "b": base})
            out.append({"check": "order", "objs": [base, top], "axis": "z", "min_gap": 0.03})
            rise = pos[top][2] - place.start["objects"][top]["position"][2]
            if rise > 0.03:
                out.append({"check": "lifted", "obj": top, "dz": round(rise - 0.015, 3)})
            chain = [top, base]
            while place.level.get(chain[-1], ("table", ()))[0] == "on":
                chain.append(place.level[chain[-1]][1][0])
            if chain[-1] in place.decided and abs(pos[chain[-1]][2] - place.start["objects"][chain[-1]]["size"][2] / 2) < 1e-3:
                out.append({"check": "stack", "objs": chain[::-1]})
        elif rel[0] == "beside":
            _, obj, partner, axis, d, aligned = rel
            pair = [partner, obj] if pos[obj]["xy".index(axis)] > pos[partner]["xy".index(axis)] else [obj, partner]
            out.append({"check": "spacing", "objs": [partner, obj], "d": d, "axis": axis})
            if aligned:
                out.append({"check": "aligned", "objs": [partner, obj], "axis": axis})
                if rng.random() < 0.3:
                    out.append({"check": "spacing", "objs": [partner, obj], "d": d})
            out.append({"check": "order", "objs": pair, "axis": axis, "min_gap": round(d / 2, 3)})
        elif rel[0] == "row":
            _, objs, axis, d = rel
            out.append({"check": "aligned", "objs": objs, "axis": axis})
            out.append({"check": "spacing", "objs": objs, "d": d, "axis": axis})
            out.append({"check": "order", "objs": objs, "axis": axis, "min_gap": round(d / 2, 3)})
        elif rel[0] == "box":
            out.append({"check": "in_box", "obj": rel[1]})
        elif rel[0] == "relation":
            out.append(rel[1])
        elif rel[0] == "free":
            out.append({"check": "on_table", "obj": rel[1]})
    names = list(place.start["objects"])
    for _ in range(3):  # orders between any two objects, moved or kept, as they end
        a, b = rng.sample(names, 2)
        axis = rng.choice("xy")
        i = "xy".index(axis)
        lo, hi = (a, b) if pos[a][i] < pos[b][i] else (b, a)
        gap = pos[hi][i] - pos[lo][i]
        if gap > 0.04:
            out.append({"check": "order", "objs": [lo, hi], "axis": axis, "min_gap": round(gap / 3, 3)})
    if len(movers) >= 3:  # an order of three moved objects along an axis, as they end
        axis = rng.choice("xy")
        i = "xy".index(axis)
        trio = sorted(rng.sample(movers, 3), key=lambda n: pos[n][i])
        steps = [pos[q][i] - pos[p][i] for p, q in zip(trio, trio[1:])]
        if min(steps) > 0.03:
            out.append({"check": "order", "objs": trio, "axis": axis, "min_gap": round(min(steps) / 2, 3)})
    if kept:
        out.append(rng.choice([{"check": "unchanged", "objs": rng.sample(kept, min(len(kept), rng.randint(1, 2)))},
                               {"check": "unchanged", "except": list(movers)}]))
    return out


def _blind(rng: random.Random, obs: dict[str, Any], movers: list[str]) -> dict[str, Any]:
    """One check drawn without a witness: it may contradict the others."""
    m = rng.choice(movers)
    names = list(obs["objects"])
    kind = rng.choice(["near_xy", "order", "spacing", "height_of", "lifted", "on_top", "aligned"])
    if kind == "near_xy":
        return {"check": "near_xy", "obj": m, "xy": [round(rng.uniform(0.35, 0.65), 2), round(rng.uniform(-0.3, 0.3), 2)]}
    if kind == "order":
        return {"check": "order", "objs": rng.sample(names, rng.choice([2, 2, 3])), "axis": rng.choice("xyz"),
                "min_gap": rng.choice([0.01, 0.05, 0.1, 0.2])}
    if kind == "spacing":
        return {"check": "spacing", "objs": rng.sample(names, 2), "d": rng.choice([0.03, 0.09, 0.12, 0.3]),
                "axis": rng.choice(["x", "y", None])}
    if kind == "height_of":
        return {"check": "height_of", "obj": m, "z": rng.choice([0.025, 0.05, 0.075, 0.2])}
    if kind == "lifted":
        return {"check": "lifted", "obj": m, "dz": rng.choice([0.02, 0.04, 0.3])}
    if kind == "on_top":
        return {"check": "on_top", "a": m, "b": rng.choice([n for n in names if n != m])}
    return {"check": "aligned", "objs": rng.sample(names, rng.choice([2, 3])), "axis": rng.choice("xy")}


def _valid(checks: list[dict[str, Any]], obs: dict[str, Any]) -> list[dict[str, Any]]:
    names = known_objects(obs)
    out = []
    for c in checks:
        norm, problems = normalize({k: v for k, v in c.items() if v is not None}, names)
        if not problems:
            out.append(norm)
    return out


def _holds(checks: list[dict[str, Any]], pre: dict[str, Any], post: dict[str, Any]) -> bool:
    return all(REGISTRY[c["check"]].evaluate(c, pre, post).passed for c in checks)


def draw_goal(rng: random.Random, blind_share: float = 0.15, scenes: tuple[str, ...] = SCENES) -> DrawnGoal:
    """A random goal: 1-4 moved objects on a random seeded layout, 2-6 checks true in a witness (and, for
    `blind_share` of the draws, one more drawn blind), not already met at the start."""
    while True:
        scene, seed = rng.choice(scenes), rng.randrange(1_000_000)
        obs = seeded_observation(scene, seed)
        names = list(obs["objects"])
        movers = rng.sample(names, rng.randint(1, min(4, len(names) - 1)))
        kept = [n for n in names if n not in movers]
        place = Placement(obs, {n: list(obs["objects"][n]["position"]) for n in kept})
        relations: list[tuple] = []
        row = movers[:rng.randint(3, len(movers))] if len(movers) >= 3 and rng.random() < ROW_SHARE else []
        if row and not _witness_row(rng, place, row, relations):
            continue
        if not all(_witness_move(rng, place, m, relations) for m in movers if m not in row):
            continue
        witness = {m: place.decided[m] for m in movers}
        post = moved_to(obs, witness)
        pool = _valid(_true_checks(rng, place, movers, relations, kept), obs)
        pool = [c for c in pool if REGISTRY[c["check"]].evaluate(c, obs, post).passed]
        goal_checks = [c for c in pool if REGISTRY[c["check"]].goal]
        if not goal_checks:
            continue
        n = rng.randint(2, 6)
        chosen = rng.sample(pool, min(n, len(pool)))
        for m in movers:  # every mover is asked to move by a goal check
            if not any(m in REGISTRY[c["check"]].moved(c) for c in chosen):
                mine = [c for c in goal_checks if m in REGISTRY[c["check"]].moved(c)]
                if mine:
                    chosen.append(rng.choice(mine))
        chosen = chosen[:6]
        if len(chosen) < 2 or _holds(chosen, obs, obs):
            continue
        blind = rng.random() < blind_share
        if blind:
            extra = _valid([_blind(rng, obs, movers)], obs)
            if not extra:
                continue
            chosen = chosen[:5] + extra
        moved = [m for m in movers if any(m in REGISTRY[c["check"]].involved(c, obs) for c in chosen)]
        return DrawnGoal(scene, seed, obs, chosen, None if blind else witness, moved)




FIXTURE_SCENES = ("workshop",)


def _fits(o: dict[str, Any], inner: dict[str, Any]) -> bool:
    """Does the object stand in the interior, whichever way it is turned?"""
    return max(o["size"][:2]) + 0.01 <= min(inner["size"][:2]) and o["size"][2] <= inner["size"][2] + 0.01


def _carries(post: dict[str, Any], name: str) -> bool:
    """Does something rest on `name` in `post` (it would float were `name` taken away)?"""
    return bool(unsupported({**post, "objects": {n: o for n, o in post["objects"].items() if n != name}}))


def draw_fixture_goal(rng: random.Random, scenes: tuple[str, ...] = FIXTURE_SCENES) -> DrawnGoal:
    """A witness placement goal on a scene with fixtures (drawers, lidded boxes) plus checks only a skill achieves:
    an object the placement part leaves alone put into a fixture (its state drawn), that fixture's joint asked
    to match, another fixture's joint, an object's yaw. The placement part keeps its witness; the skill's part
    has none here (a joint and a yaw are not in a witness of centres), so such a draw is judged on the placement
    part: sub-goals whose checks pass on the predicted state, and the rest named as left to the skill."""
    while True:
        base = draw_goal(rng, blind_share=0.0, scenes=scenes)
        obs = base.observation
        table = obs.get("articulated") or {}
        named = {o for c in base.checks for o in REGISTRY[c["check"]].involved(c, obs)}
        extra: list[dict[str, Any]] = []
        into: list[str] = []
        # nor one the witness's final state rests something on (a support no check names): it stays put
        post = moved_to(obs, base.witness or {})
        spare = [o for o in obs["objects"] if o not in named and o not in (base.witness or {})
                 and not _carries(post, o)]
        for name in rng.sample(spare, min(len(spare), rng.randint(0, 2))):
            roomy = [f for f, e in table.items() if _fits(obs["objects"][name], e["interior"])]
            if not roomy:
                continue
            f = into[0] if into and rng.random() < 0.5 and into[0] in roomy else rng.choice(roomy)
            state = rng.choice(("any", "open", "closed"))
            extra.append({"check": "in_container", "obj": name, "container": f, "state": state})
            into.append(f)
            if state != "any" and rng.random() < 0.5:
                extra.append({"check": "is_closed" if state == "closed" else "is_open", "obj": f})
        others = [f for f in table if f not in into]
        if others and rng.random() < 0.3:
            f = rng.choice(others)
            extra.append(rng.choice([{"check": "is_open", "obj": f},
                                     {"check": "joint_at", "obj": f, "value": round(rng.uniform(*table[f]["limits"]), 3)}]))
        cubes = [o for o, v in obs["objects"].items() if v["shape"] == "box" and o not in named]
        if cubes and rng.random() < 0.3:
            extra.append({"check": "yaw_is", "obj": rng.choice(cubes), "yaw": round(rng.uniform(-0.7, 0.7), 3)})
        extra = _valid(extra, obs)
        if extra:
            return DrawnGoal(base.scene, base.seed, obs, base.checks + extra[:3], base.witness, base.movers)
