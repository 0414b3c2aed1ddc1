"""What each check predicate measures on observation dicts: the geometry behind `checks.PREDICATES`.

It is the goal model's (rvlab.goals), below the agents, so the predicate registry and the solver measure with
the same functions the critic does. Separate from rvlab.goals.vocabulary because that module is the one table (names, arguments, docs, validation,
the prompt vocabulary and the JSON schema) and this one is only arithmetic on positions and sizes: one function
per predicate, `(arguments, pre, post) -> (passed, detail, measured)`, called by `checks.evaluate` with
arguments that `checks.normalize_check` has already validated and filled in. The details are the text the
planner's feedback and the report show, so their wording is part of the prompts. `half_extents_xy` is here
because the predicates measure footprints with it; the layout, the ladder, the curriculum and decompose use it
as `checks.half_extents_xy`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

Obs = Mapping[str, Any]

AXES = {"x": 0, "y": 1, "z": 2}


class CheckError(ValueError):
    """A check cannot be evaluated (bad arguments, object missing from the observation)."""


# --------------------------------------------------------------------------------------------- geometry

def _obj(obs: Obs, name: str) -> Mapping[str, Any]:
    objects = obs.get("objects") or {}
    if name not in objects:
        raise CheckError(f"object {name!r} is not in the observation; objects are {', '.join(objects) or 'none'}")
    return objects[name]


def _pos(obs: Obs, name: str) -> list[float]:
    return [float(v) for v in _obj(obs, name)["position"]]


def _size(obs: Obs, name: str) -> list[float]:
    return [float(v) for v in _obj(obs, name).get("size", [0.05, 0.05, 0.05])]


def half_extents_xy(o: Mapping[str, Any]) -> tuple[float, float]:
    """Half extents of an object's axis-aligned footprint, accounting for its yaw."""
    sx, sy = float(o.get("size", [0.05, 0.05])[0]), float(o.get("size", [0.05, 0.05])[1])
    yaw = float(o.get("yaw", 0.0) or 0.0)
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    if o.get("shape") == "cylinder":
        return sx / 2, sy / 2
    return (c * sx + s * sy) / 2, (s * sx + c * sy) / 2


OPEN_FINGERS = 0.08
"""How far the gripper's fingers open (m; rvlab.sim.panda.MAX_WIDTH, tested equal): a box wider than this both
ways cannot be grasped."""


def pushed_only(o: Mapping[str, Any]) -> bool:
    """Can the object only be pushed: a box the open fingers cannot straddle either way? Such an object never
    leaves the table: nothing can lift it onto another object, into a container or to a height."""
    size = o.get("size", [0.05, 0.05, 0.05])
    return o.get("shape", "box") == "box" and min(float(size[0]), float(size[1])) > OPEN_FINGERS


def resting_z(o: Mapping[str, Any], floor: float = 0.0) -> float:
    """The centre height of an object resting on a surface at `floor` (the table top 0, a support's top, the
    box's floor): the one resting-height rule that the predicates measure against and the curriculum and the
    decomposition place targets with."""
    return floor + float(o.get("size", [0.05, 0.05, 0.05])[2]) / 2


def top_z(o: Mapping[str, Any]) -> float:
    """The height of an object's top face (what something resting on it stands on)."""
    return float(o["position"][2]) + float(o.get("size", [0.05, 0.05, 0.05])[2]) / 2


def shifted_xy(point: Sequence[float], dx: float, dy: float) -> list[float]:
    """`point` ([x, y] or [x, y, z]) moved by (dx, dy) on the table, its height kept as written, rounded to a
    micrometre: how a written target and a skill's default equal to it follow a layout's shift
    (rvlab.tasks.reverify)."""
    return [round(point[0] + dx, 6), round(point[1] + dy, 6), *point[2:]]


def _r(v: float) -> float:
    return round(float(v), 4)


def _rv(vs: Sequence[float]) -> list[float]:
    return [_r(v) for v in vs]


def _not_held(obs: Obs, name: str) -> bool:
    return obs.get("holding") != name


# ------------------------------------------------------------------------------------------- predicates

def at(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    p, target, tol = _pos(post, a["obj"]), a["xyz"], a["tol"]
    err = math.dist(p, target)
    ok = err <= tol
    return ok, (f"{a['obj']} at {_rv(p)}, {err:.4f} m from target {_rv(target)} "
                f"({'<=' if ok else '>'} tol {tol})"), {"position": _rv(p), "target": _rv(target), "error": _r(err),
                                                       "tol": tol}


def near_xy(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    p, target, tol = _pos(post, a["obj"]), a["xy"], a["tol"]
    err = math.hypot(p[0] - target[0], p[1] - target[1])
    ok = err <= tol
    return ok, (f"{a['obj']} xy {_rv(p[:2])}, {err:.4f} m from target {_rv(target)} "
                f"({'<=' if ok else '>'} tol {tol})"), {"position": _rv(p), "target": _rv(target), "error": _r(err),
                                                       "tol": tol}


def _rests_on(post: Obs, top: str, base: str, tol: float) -> tuple[bool, dict[str, Any]]:
    to, bo = _obj(post, top), _obj(post, base)
    pt, pb = _pos(post, top), _pos(post, base)
    expected = (_size(post, top)[2] + _size(post, base)[2]) / 2
    gap = pt[2] - pb[2]
    (tx, ty), (bx, by) = half_extents_xy(to), half_extents_xy(bo)
    overlap_x = (tx + bx) - abs(pt[0] - pb[0])
    overlap_y = (ty + by) - abs(pt[1] - pb[1])
    ok = abs(gap - expected) <= tol and overlap_x > 0 and overlap_y > 0
    return ok, {"base": base, "z_gap": _r(gap), "expected_gap": _r(expected), "dx": _r(pt[0] - pb[0]),
                "dy": _r(pt[1] - pb[1]), "overlap_x": _r(overlap_x), "overlap_y": _r(overlap_y)}


def on_top(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    bases = a["b"] if isinstance(a["b"], list) else [a["b"]]
    per_base = []
    ok = _not_held(post, a["a"])
    for base in bases:
        rest_ok, m = _rests_on(post, a["a"], base, a["tol"])
        ok = ok and rest_ok
        per_base.append(m)
    parts = [f"on {m['base']}: z gap {m['z_gap']:.4f} (expected {m['expected_gap']:.4f} +-{a['tol']}), "
             f"xy overlap {m['overlap_x']:.4f} x {m['overlap_y']:.4f}" for m in per_base]
    held = "" if _not_held(post, a["a"]) else "; still held by the gripper"
    return ok, f"{a['a']} " + "; ".join(parts) + held, {"supports": per_base, "held": not _not_held(post, a["a"]),
                                                          "position": _rv(_pos(post, a["a"]))}


def in_box(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    box = post.get("box")
    if not box:
        raise CheckError("in_box: this scene has no box")
    p = _pos(post, a["obj"])
    bp, (ix, iy, wall) = box["position"], box["size"]
    dx, dy, dz = p[0] - bp[0], p[1] - bp[1], p[2] - bp[2]
    inside_xy = abs(dx) <= ix / 2 and abs(dy) <= iy / 2
    below_top = -a["tol"] <= dz < wall
    ok = inside_xy and below_top and _not_held(post, a["obj"])
    detail = (f"{a['obj']} offset from box centre ({dx:.4f}, {dy:.4f}) vs inner half size ({ix / 2:.4f}, {iy / 2:.4f}); "
              f"centre {dz:.4f} above the floor (wall height {wall:.4f})")
    if not _not_held(post, a["obj"]):
        detail += "; still held by the gripper"
    return ok, detail, {"dx": _r(dx), "dy": _r(dy), "half_inner": [_r(ix / 2), _r(iy / 2)], "z_above_floor": _r(dz),
                        "wall_height": _r(wall), "held": not _not_held(post, a["obj"])}


def aligned(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    across = 1 - AXES[a["axis"]]  # a row along x has equal y
    values = [_pos(post, o)[across] for o in a["objs"]]
    mean = sum(values) / len(values)
    dev = max(abs(v - mean) for v in values)
    ok = dev <= a["tol"]
    other = "xy"[across]
    return ok, (f"{', '.join(a['objs'])} along {a['axis']}: {other} values {_rv(values)}, max deviation {dev:.4f} "
                f"({'<=' if ok else '>'} tol {a['tol']})"), {"values": _rv(values), "max_deviation": _r(dev),
                                                            "tol": a["tol"]}


def spacing(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    ps = [_pos(post, o) for o in a["objs"]]
    if a.get("axis"):
        i = AXES[a["axis"]]
        dists = [abs(q[i] - p[i]) for p, q in zip(ps, ps[1:])]
    else:
        dists = [math.hypot(q[0] - p[0], q[1] - p[1]) for p, q in zip(ps, ps[1:])]
    err = max(abs(d - a["d"]) for d in dists)
    ok = err <= a["tol"]
    return ok, (f"{', '.join(a['objs'])}: neighbour distances {_rv(dists)} vs {a['d']}, max error {err:.4f} "
                f"({'<=' if ok else '>'} tol {a['tol']})"), {"distances": _rv(dists), "max_error": _r(err),
                                                            "tol": a["tol"]}


def order(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    i = AXES[a["axis"]]
    values = [_pos(post, o)[i] for o in a["objs"]]
    steps = [q - p for p, q in zip(values, values[1:])]
    ok = all(s >= a["min_gap"] for s in steps)
    return ok, (f"{', '.join(a['objs'])}: {a['axis']} = {_rv(values)} "
                f"({'increasing' if ok else 'not increasing'} by at least {a['min_gap']})"), {
        "values": _rv(values), "steps": _rv(steps)}


def unchanged_keeps(a: Mapping[str, Any], name: str) -> bool:
    """Whether an `unchanged` check keeps `name` where it is: named in its objs, or (without objs) not in its
    except. Needs no scene, so what a task moves can be read from its checks alone (`checks.moving_objects`)."""
    if a.get("objs"):
        return name in a["objs"]
    return name not in (a.get("except") or [])


def unchanged_objs(a: Mapping[str, Any], pre: Obs) -> list[str]:
    """The objects an `unchanged` check keeps where they are (its objs, or every object but its except)."""
    if a.get("objs"):
        return list(a["objs"])
    return [o for o in (pre.get("objects") or {}) if unchanged_keeps(a, o)]


def unchanged(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    moved = {o: math.dist(_pos(pre, o), _pos(post, o)) for o in unchanged_objs(a, pre)}
    bad = {o: d for o, d in moved.items() if d > a["tol"]}
    ok = not bad
    detail = (f"{len(moved)} object(s) stayed within {a['tol']} m" if ok else
              "moved: " + ", ".join(f"{o} by {d:.4f} m" for o, d in bad.items()) + f" (tol {a['tol']})")
    return ok, detail, {"displacement": {o: _r(d) for o, d in moved.items()}, "tol": a["tol"]}


def lifted(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    dz = _pos(post, a["obj"])[2] - _pos(pre, a["obj"])[2]
    ok = dz >= a["dz"]
    return ok, f"{a['obj']} rose {dz:.4f} m ({'>=' if ok else '<'} {a['dz']})", {"dz": _r(dz), "required": a["dz"]}


def height_of(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    z = _pos(post, a["obj"])[2]
    err = abs(z - a["z"])
    ok = err <= a["tol"]
    return ok, f"{a['obj']} centre z {z:.4f} vs {a['z']} ({'<=' if ok else '>'} tol {a['tol']})", {
        "z": _r(z), "target": a["z"], "error": _r(err)}


def on_table(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    z, h = _pos(post, a["obj"])[2], _size(post, a["obj"])[2]
    err = abs(z - resting_z(_obj(post, a["obj"])))
    ok = err <= a["tol"] and _not_held(post, a["obj"])
    held = "" if _not_held(post, a["obj"]) else "; still held by the gripper"
    return ok, f"{a['obj']} centre z {z:.4f}, resting on the table means {h / 2:.4f} (tol {a['tol']}){held}", {
        "z": _r(z), "expected": _r(h / 2), "error": _r(err), "held": not _not_held(post, a["obj"])}


def stack(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    objs, tol = a["objs"], a["tol"]
    ok_table, d_table, m_table = on_table({"obj": objs[0], "tol": tol}, pre, post)
    levels, ok = [m_table], ok_table
    parts = [d_table]
    for base, top in zip(objs, objs[1:]):
        rest_ok, m = _rests_on(post, top, base, tol)
        rest_ok = rest_ok and _not_held(post, top)
        ok = ok and rest_ok
        levels.append(m)
        parts.append(f"{top} on {base}: z gap {m['z_gap']:.4f} (expected {m['expected_gap']:.4f}), "
                     f"xy offset ({m['dx']:.4f}, {m['dy']:.4f})")
    return ok, "; ".join(parts), {"levels": levels}
