"""The programmatic critic: a small vocabulary of predicates evaluated on observation dicts.

A task proposal carries its success conditions as JSON checks, e.g.
    {"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01}
Schema: an object with `check` (the predicate name) plus that predicate's arguments (see `PREDICATES`,
`vocabulary_text()` and `CHECK_SCHEMA`). Aliases a small model tends to write are accepted: `predicate`
or `type` for `check`, `object` for `obj`, `objects` for `objs`. Lengths are metres, observation shapes as
in docs/ARCHITECTURE.md. Predicates about resting (on_top, in_box, on_table, stack) also require that the
gripper has let go of the object. Each evaluation returns a `CheckResult` with the measured numbers, so a failure
says by how much (the planner's next attempt and the report both need the numbers, not just "failed").

The robot is accurate to about a millimetre, so tolerances default to 1 cm and may not exceed 5 cm:
wide tolerances were the reference system's workaround for a robot that missed by centimetres.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Collection, Mapping, Sequence

Obs = Mapping[str, Any]

DEFAULT_TOL = 0.01
MAX_TOL = 0.05
AXES = {"x": 0, "y": 1, "z": 2}


class CheckError(ValueError):
    """A check cannot be evaluated (bad arguments, object missing from the observation)."""


@dataclass
class CheckResult:
    name: str
    passed: bool
    detail: str
    measured: dict[str, Any]
    check: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "passed": self.passed, "detail": self.detail, "measured": self.measured,
                "check": self.check}


@dataclass(frozen=True)
class Arg:
    """One predicate argument. kind: object, objects, object_or_objects, xyz, xy, number, axis."""

    name: str
    kind: str
    required: bool = True
    default: Any = None
    low: float | None = None  # numbers: allowed range (low exclusive when 0)
    high: float | None = None
    axes: tuple[str, ...] = ("x", "y")
    min_items: int = 1


@dataclass(frozen=True)
class Predicate:
    name: str
    args: tuple[Arg, ...]
    doc: str
    fn: Callable[[dict[str, Any], Obs, Obs], tuple[bool, str, dict[str, Any]]]
    goal: bool = True  # asks for a change (False for guards such as `unchanged`)
    moves: tuple[str, ...] = ()  # argument names whose objects the task moves

    def signature(self) -> str:
        parts = [a.name if a.required else f"{a.name}={a.default}" for a in self.args]
        return f"{self.name}({', '.join(parts)})"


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


def _r(v: float) -> float:
    return round(float(v), 4)


def _rv(vs: Sequence[float]) -> list[float]:
    return [_r(v) for v in vs]


def _not_held(obs: Obs, name: str) -> bool:
    return obs.get("holding") != name


# ------------------------------------------------------------------------------------------- predicates

def _at(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    p, target, tol = _pos(post, a["obj"]), a["xyz"], a["tol"]
    err = math.dist(p, target)
    ok = err <= tol
    return ok, (f"{a['obj']} at {_rv(p)}, {err:.4f} m from target {_rv(target)} "
                f"({'<=' if ok else '>'} tol {tol})"), {"position": _rv(p), "target": _rv(target), "error": _r(err),
                                                       "tol": tol}


def _near_xy(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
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


def _on_top(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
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


def _in_box(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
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


def _aligned(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    across = 1 - AXES[a["axis"]]  # a row along x has equal y
    values = [_pos(post, o)[across] for o in a["objs"]]
    mean = sum(values) / len(values)
    dev = max(abs(v - mean) for v in values)
    ok = dev <= a["tol"]
    other = "xy"[across]
    return ok, (f"{', '.join(a['objs'])} along {a['axis']}: {other} values {_rv(values)}, max deviation {dev:.4f} "
                f"({'<=' if ok else '>'} tol {a['tol']})"), {"values": _rv(values), "max_deviation": _r(dev),
                                                            "tol": a["tol"]}


def _spacing(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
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


def _order(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    i = AXES[a["axis"]]
    values = [_pos(post, o)[i] for o in a["objs"]]
    steps = [q - p for p, q in zip(values, values[1:])]
    ok = all(s >= a["min_gap"] for s in steps)
    return ok, (f"{', '.join(a['objs'])}: {a['axis']} = {_rv(values)} "
                f"({'increasing' if ok else 'not increasing'} by at least {a['min_gap']})"), {
        "values": _rv(values), "steps": _rv(steps)}


def _unchanged_objs(a: dict[str, Any], pre: Obs) -> list[str]:
    if a.get("objs"):
        return list(a["objs"])
    excluded = set(a.get("except") or [])
    return [o for o in (pre.get("objects") or {}) if o not in excluded]


def _unchanged(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    moved = {o: math.dist(_pos(pre, o), _pos(post, o)) for o in _unchanged_objs(a, pre)}
    bad = {o: d for o, d in moved.items() if d > a["tol"]}
    ok = not bad
    detail = (f"{len(moved)} object(s) stayed within {a['tol']} m" if ok else
              "moved: " + ", ".join(f"{o} by {d:.4f} m" for o, d in bad.items()) + f" (tol {a['tol']})")
    return ok, detail, {"displacement": {o: _r(d) for o, d in moved.items()}, "tol": a["tol"]}


def _lifted(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    dz = _pos(post, a["obj"])[2] - _pos(pre, a["obj"])[2]
    ok = dz >= a["dz"]
    return ok, f"{a['obj']} rose {dz:.4f} m ({'>=' if ok else '<'} {a['dz']})", {"dz": _r(dz), "required": a["dz"]}


def _height_of(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    z = _pos(post, a["obj"])[2]
    err = abs(z - a["z"])
    ok = err <= a["tol"]
    return ok, f"{a['obj']} centre z {z:.4f} vs {a['z']} ({'<=' if ok else '>'} tol {a['tol']})", {
        "z": _r(z), "target": a["z"], "error": _r(err)}


def _on_table(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    z, h = _pos(post, a["obj"])[2], _size(post, a["obj"])[2]
    err = abs(z - h / 2)
    ok = err <= a["tol"] and _not_held(post, a["obj"])
    held = "" if _not_held(post, a["obj"]) else "; still held by the gripper"
    return ok, f"{a['obj']} centre z {z:.4f}, resting on the table means {h / 2:.4f} (tol {a['tol']}){held}", {
        "z": _r(z), "expected": _r(h / 2), "error": _r(err), "held": not _not_held(post, a["obj"])}


def _stack(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    objs, tol = a["objs"], a["tol"]
    ok_table, d_table, m_table = _on_table({"obj": objs[0], "tol": tol}, pre, post)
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


PREDICATES: dict[str, Predicate] = {p.name: p for p in (
    Predicate("at", (Arg("obj", "object"), Arg("xyz", "xyz"), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "centre within tol of xyz", _at, moves=("obj",)),
    Predicate("near_xy", (Arg("obj", "object"), Arg("xy", "xy"), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "centre within tol of xy, any height", _near_xy, moves=("obj",)),
    Predicate("on_top", (Arg("a", "object"), Arg("b", "object_or_objects"),
                         Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "a rests on b (b may be a list: a rests across all)", _on_top, moves=("a",)),
    Predicate("in_box", (Arg("obj", "object"), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "obj lies inside the box", _in_box,
              moves=("obj",)),
    Predicate("aligned", (Arg("objs", "objects", min_items=2), Arg("axis", "axis"),
                          Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "a straight row along axis", _aligned, moves=("objs",)),
    Predicate("spacing", (Arg("objs", "objects", min_items=2), Arg("d", "number", low=0, high=0.5),
                          Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL),
                          Arg("axis", "axis", False, None)),
              "neighbours in list order d apart", _spacing,
              moves=("objs",)),
    Predicate("order", (Arg("objs", "objects", min_items=2), Arg("axis", "axis", axes=("x", "y", "z")),
                        Arg("min_gap", "number", False, 0.01, 0, 0.5)),
              "coordinate on axis increases in list order", _order, moves=("objs",)),
    Predicate("unchanged", (Arg("objs", "objects", False, None), Arg("except", "objects", False, None),
                            Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "objs (or all but except) did not move", _unchanged, goal=False),
    Predicate("lifted", (Arg("obj", "object"), Arg("dz", "number", low=0, high=0.5)),
              "centre rose by at least dz", _lifted, moves=("obj",)),
    Predicate("height_of", (Arg("obj", "object"), Arg("z", "number", low=-0.001, high=0.6),
                            Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "centre height within tol of z", _height_of, moves=("obj",)),
    Predicate("on_table", (Arg("obj", "object"), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "resting on the table", _on_table, goal=False),
    Predicate("stack", (Arg("objs", "objects", min_items=2), Arg("tol", "number", False, DEFAULT_TOL, 0, MAX_TOL)),
              "a tower, bottom first, on the table", _stack, moves=("objs",)),
)}

ALIASES = {"predicate": "check", "type": "check", "object": "obj", "objects": "objs"}


# ------------------------------------------------------------------------------------------ validation

def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_FILLER = {"the", "a", "an", "one", "object"}


def resolve_name(value: Any, objects: Collection[str] | None) -> Any:
    """An object written the way people (and small models) write it, `green_cube`, `the yellow cube`,
    `Cube_Red`, as the one scene object whose name has the same words; anything else unchanged (validation
    then names the problem). Only an unambiguous match is taken."""
    if objects is None or not isinstance(value, str) or value in objects:
        return value
    words = {w for w in re.split(r"[^a-z0-9]+", value.lower()) if w and w not in _FILLER}
    if not words:
        return value
    same = [o for o in objects if set(re.split(r"[^a-z0-9]+", o.lower())) == words]
    return same[0] if len(same) == 1 else value


def _check_arg(pred: str, arg: Arg, value: Any, objects: Collection[str] | None) -> tuple[Any, list[str]]:
    """Validate and normalise one argument value: (value, problems)."""
    where = f"check {pred}: {arg.name!r}"
    allowed = ", ".join(objects) if objects is not None else ""

    def known(name: Any) -> list[str]:
        if not isinstance(name, str):
            return [f"{where} must name an object (a string), got {name!r}"]
        if objects is not None and name not in objects:
            return [f"{where}: unknown object {name!r}; objects are {allowed}"]
        return []

    if arg.kind == "object":
        value = resolve_name(value, objects)
        return value, known(value)
    if arg.kind in ("objects", "object_or_objects"):
        if arg.kind == "object_or_objects" and isinstance(value, str):
            value = resolve_name(value, objects)
            return value, known(value)
        if not isinstance(value, list) or not value:
            return value, [f"{where} must be a list of object names"]
        value = [resolve_name(v, objects) for v in value]
        problems = [p for v in value for p in known(v)]
        if len(set(map(str, value))) != len(value):
            problems.append(f"{where} lists an object twice: {value}")
        if len(value) < arg.min_items:
            problems.append(f"{where} needs at least {arg.min_items} objects, got {len(value)}")
        return value, problems
    if arg.kind in ("xyz", "xy"):
        n = 3 if arg.kind == "xyz" else 2
        if not isinstance(value, (list, tuple)) or len(value) != n or not all(_is_number(v) for v in value):
            return value, [f"{where} must be a list of {n} numbers (metres), got {value!r}"]
        return [float(v) for v in value], []
    if arg.kind == "number":
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                return value, [f"{where} must be a number, got {value!r}"]
        if not _is_number(value):
            return value, [f"{where} must be a number, got {value!r}"]
        low, high = arg.low, arg.high
        if (low is not None and (value <= low if low == 0 else value < low)) or (high is not None and value > high):
            return value, [f"{where} = {value} is out of range ({'>' if low == 0 else '>='} {low}, <= {high})"]
        return float(value), []
    if arg.kind == "axis":
        if value not in arg.axes:
            return value, [f"{where} must be one of {', '.join(arg.axes)}, got {value!r}"]
        return value, []
    raise AssertionError(arg.kind)


def normalize_check(check: Any, objects: Collection[str] | None = None) -> tuple[dict[str, Any], list[str]]:
    """Validate one check against the vocabulary (and the scene's object names when given).

    Returns the check with aliases resolved and defaults filled in, and a list of problems, each naming
    what is allowed. An empty problem list means the check can be evaluated.
    """
    if not isinstance(check, Mapping):
        return {}, [f"a check must be a JSON object like {{\"check\": \"near_xy\", ...}}, got {check!r}"]
    data = {ALIASES.get(k, k): v for k, v in check.items()}
    name = data.get("check")
    if name not in PREDICATES:
        return dict(data), [f"unknown check {name!r}; allowed: {', '.join(PREDICATES)}"]
    pred = PREDICATES[name]
    out: dict[str, Any] = {"check": name}
    problems: list[str] = []
    arg_names = [a.name for a in pred.args]
    for key in data:
        if key != "check" and key not in arg_names:
            problems.append(f"check {name}: unknown argument {key!r}; arguments are {', '.join(arg_names)}")
    movable = [o for o in objects if o != "box"] if objects is not None else None
    for arg in pred.args:
        if arg.name not in data or data[arg.name] is None:
            if arg.required:
                problems.append(f"check {name}: missing argument {arg.name!r} ({pred.signature()})")
            elif arg.default is not None:
                out[arg.name] = arg.default
            continue
        value, arg_problems = _check_arg(name, arg, data[arg.name], movable)
        problems += arg_problems
        out[arg.name] = value
    if name == "unchanged" and not out.get("objs") and "except" not in out:
        problems.append("check unchanged: give 'objs' (objects that must not move) or 'except' "
                        "(every other object must not move)")
    if name == "on_top" and not problems:
        bases = out["b"] if isinstance(out["b"], list) else [out["b"]]
        if out["a"] in bases:
            problems.append(f"check on_top: an object cannot rest on itself ({out['a']!r})")
    if name == "stack" and not problems and len(out["objs"]) < 2:
        problems.append("check stack: needs at least 2 objects, bottom first")
    return out, problems


def validate_checks(checks: Any, objects: Collection[str] | None = None) -> tuple[list[dict[str, Any]], list[str]]:
    """Normalise a list of checks; problems are prefixed with the check's index."""
    if not isinstance(checks, list):
        return [], [f"'checks' must be a list of check objects, got {type(checks).__name__}"]
    out, problems = [], []
    for i, check in enumerate(checks):
        normalised, ps = normalize_check(check, objects)
        out.append(normalised)
        problems += [f"checks[{i}]: {p}" for p in ps]
    return out, problems


def evaluate(check: Mapping[str, Any], pre: Obs, post: Obs) -> CheckResult:
    """Evaluate one check on the pre/post observations; never raises (a bad check is a failed result)."""
    normalised, problems = normalize_check(check)
    name = str(normalised.get("check", "invalid"))
    if problems:
        return CheckResult(name, False, "invalid check: " + "; ".join(problems), {}, dict(check))
    try:
        passed, detail, measured = PREDICATES[name].fn(normalised, pre, post)
    except CheckError as exc:
        return CheckResult(name, False, str(exc), {}, normalised)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        return CheckResult(name, False, f"could not evaluate on this observation: {exc!r}", {}, normalised)
    return CheckResult(name, bool(passed), f"{name}: {detail}", measured, normalised)


def evaluate_all(checks: Sequence[Mapping[str, Any]], pre: Obs, post: Obs) -> list[CheckResult]:
    return [evaluate(c, pre, post) for c in checks]


def all_passed(results: Sequence[CheckResult]) -> bool | None:
    """True/False, or None when there were no checks (nothing was verified programmatically)."""
    return None if not results else all(r.passed for r in results)


def moved_objects(checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """The objects a task's checks ask to move (targets, supports excluded), in first-mention order."""
    out: list[str] = []
    for check in checks:
        pred = PREDICATES.get(str(check.get("check")))
        if pred is None:
            continue
        for arg in pred.moves:
            value = check.get(arg)
            for name in value if isinstance(value, list) else [value]:
                if isinstance(name, str) and name not in out:
                    out.append(name)
    return out


def format_results(results: Sequence[CheckResult], only_failed: bool = False) -> str:
    lines = [f"{'PASS' if r.passed else 'FAIL'} {r.detail}" for r in results if not (only_failed and r.passed)]
    return "\n".join(lines) if lines else "(none)"


def vocabulary_text() -> str:
    """The predicate list for the curriculum prompt: one compact line each."""
    return "\n".join(f"- {p.signature()}: {p.doc}" for p in PREDICATES.values())


# ---------------------------------------------------------------------------------------- JSON schema

def _arg_schema(arg: Arg) -> dict[str, Any]:
    number = {"type": "number"}
    name = {"type": "string"}
    names = {"type": "array", "items": name, "minItems": arg.min_items}
    return {
        "object": name, "objects": names, "object_or_objects": {"anyOf": [name, names]},
        "xyz": {"type": "array", "items": number, "minItems": 3, "maxItems": 3},
        "xy": {"type": "array", "items": number, "minItems": 2, "maxItems": 2},
        "number": number, "axis": {"type": "string", "enum": list(arg.axes)},
    }[arg.kind]


def predicate_schema(pred: Predicate) -> dict[str, Any]:
    props: dict[str, Any] = {"check": {"type": "string", "enum": [pred.name]}}
    props.update({a.name: _arg_schema(a) for a in pred.args})
    return {"type": "object", "properties": props, "required": ["check"] + [a.name for a in pred.args if a.required],
            "additionalProperties": False}


CHECK_SCHEMA: dict[str, Any] = {"anyOf": [predicate_schema(p) for p in PREDICATES.values()]}
"""JSON schema of one check (for structured output of task proposals)."""
