"""Predicates over drawers, lids and yaws: a joint at a value, open, closed; inside a container (a drawer, a
lidded box or the open box) with its lid or drawer closed or not; an object's yaw modulo its symmetry, or turned
by an angle.

Why they declare `LeftToSkill`: none of them is a placement of object centres. Opening a drawer is a pull on
its handle, a yaw is a turn of the hand, and a place inside a drawer exists only once the drawer is out; the
solver (rvlab.goals.solver) breaks these down no further and says so in its notes instead of pretending a
pick-and-place does them. They are registered with vocabulary "articulated", so prompts and schemas that list
the "basic" vocabulary (every recorded prompt) are unchanged; `vocabularies_for(obs)` names the vocabularies a
scene's observation can use, for a prompt that should offer them.

The joint states are read from the observation's `articulated` table (rvlab.sim.world), present only in a
scene with fixtures; yaws from the objects' `yaw` (the body's own rotation, continuous through a turn).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

from rvlab.goals.args import Arg, tol_arg
from rvlab.goals.constraints import LeftToSkill
from rvlab.goals.geometry import CheckError, half_extents_xy
from rvlab.goals.predicates import REGISTRY, GoalPredicate, normalize, register

__all__ = ["CLOSED_FRACTION", "LID_CLOSE_PAST", "LID_SETTLE", "VOCABULARY", "Inside", "IsClosed", "IsOpen", "JointAt", "TurnedBy", "YawIs",
           "symmetry_of", "vocabularies_for"]

Obs = Mapping[str, Any]
VOCABULARY = "articulated"
CLOSED_FRACTION = 0.05
"""A drawer or lid counts as closed at most this fraction of its travel open (a drawer's 5 mm in 10 cm)."""
YAW_TOL = 0.1  # rad, ~6 degrees


def vocabularies_for(obs: Obs) -> tuple[str, ...]:
    """The predicate vocabularies an observation's scene can use: "basic" always, "articulated" with fixtures."""
    return ("basic", VOCABULARY) if obs.get("articulated") else ("basic",)


def _fixture(obs: Obs, name: str) -> Mapping[str, Any]:
    table = obs.get("articulated") or {}
    if name not in table:
        raise CheckError(f"no drawer or lidded box {name!r} in this scene; they are {', '.join(table) or 'none'}")
    return table[name]


def _wrap(angle: float, period: float = 2 * math.pi) -> float:
    """`angle` into [-period/2, period/2)."""
    return (angle + period / 2) % period - period / 2


def symmetry_of(o: Mapping[str, Any]) -> float:
    """The turn after which an object looks the same: a square box a quarter turn, any other box a half turn."""
    if o.get("shape") != "box":
        raise CheckError("a cylinder looks the same at every yaw; a yaw check needs a box")
    sx, sy = float(o["size"][0]), float(o["size"][1])
    return math.pi / 2 if abs(sx - sy) < 1e-6 else math.pi


def _obj(obs: Obs, name: str) -> Mapping[str, Any]:
    objects = obs.get("objects") or {}
    if name not in objects:
        raise CheckError(f"object {name!r} is not in the observation; objects are {', '.join(objects) or 'none'}")
    return objects[name]


class _Articulated(GoalPredicate):
    vocabulary = VOCABULARY
    why = ""
    rest_is_joint = False  # once its objects are placed, all that is left of it is its `joint_checks`

    def involved(self, a, obs):
        return [a["obj"]] if "obj" in a and a["obj"] in (obs.get("objects") or {}) else []

    def constraints(self, a, obs, source):
        return [LeftToSkill(source, tuple(self.involved(a, obs)), self.why)]

    def joint_checks(self, a: dict[str, Any], obs: Obs) -> list[dict[str, Any]]:
        """The joint checks (of `_Joint` predicates) this check asks of a fixture's final state: what the
        joint moves after the placements must meet (rvlab.agents.joint_moves)."""
        return []


# --- joints ---------------------------------------------------------------------------------------------------


LID_SETTLE = math.radians(8)
"""How far past the asked fraction a lid is carried open: let go there, it settles back a few degrees."""
LID_CLOSE_PAST = math.radians(5)
"""How far past closed a lid is carried down: the walls stop it, so it ends shut however it was held."""


class _Joint(_Articulated):
    direction = 0  # +1 a check that opens, -1 one that closes, 0 a joint set to a value (either way)
    example = "handle"  # a joint moves through its handle: the planner's example carries one, no pick-and-place
    rest_is_joint = True

    def target(self, a: dict[str, Any], fixture: Mapping[str, Any]) -> float:
        """The joint value the hand carries the joint to so that the check passes (metres or radians)."""
        raise NotImplementedError

    def joint_checks(self, a, obs):
        return [a]

    def accepted(self, a: dict[str, Any], fixture: Mapping[str, Any]) -> tuple[float, float]:
        """The joint positions at which the check passes, [low, high] (metres or radians): what two checks on
        one joint must share for a final state to meet both (`joint_conflict`)."""
        raise NotImplementedError

    def travel(self, a: dict[str, Any], obs: Obs) -> float | None:
        """How far the hand must carry the joint from where it is now for this check to pass: metres along a
        drawer's pull direction or radians about a lid's hinge, + opening; None when it passes already.

        Why rvlab computes it: the model writes the carry (a copy of the handle example with this number as
        its default) and never works out a joint's travel from limits and fractions itself."""
        fixture = _fixture(obs, a["obj"])
        if self.measure(a, obs, obs)[0]:
            return None
        return round(self.target(a, fixture) - float(fixture["joint_position"]), 4)


def _joint_at(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    f = _fixture(post, a["obj"])
    q = float(f["joint_position"])
    ok = abs(q - a["value"]) <= a["tol"]
    return ok, f"{a['obj']} joint at {q:.4f} (asked {a['value']:.4f} +- {a['tol']:.4f})", {"joint_position": q}


def _is_open(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    frac = float(_fixture(post, a["obj"])["open_fraction"])
    return frac >= a["fraction"], f"{a['obj']} open {frac:.2f} of its travel (asked >= {a['fraction']:.2f})", \
        {"open_fraction": frac}


def _is_closed(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    frac = float(_fixture(post, a["obj"])["open_fraction"])
    return frac <= a["tol"], f"{a['obj']} open {frac:.2f} of its travel (closed is <= {a['tol']:.2f})", \
        {"open_fraction": frac}


@register
class JointAt(_Joint):
    name, doc = "joint_at", "a drawer's travel (m) or a lid's angle (rad) within tol of value"
    args = (Arg("obj", "fixture"), Arg("value", "number", low=-0.001, high=math.pi), tol_arg())
    phrasings = {"": ("set {obj} to {value:num}", "bring {obj}'s joint to {value:num}")}
    measure = staticmethod(_joint_at)
    why = "a joint moves only when the hand pulls or pushes its handle"

    def words(self, a):
        return f"set {a['obj']} to {a['value']:g}"

    def target(self, a, fixture):
        return float(a["value"])

    def accepted(self, a, fixture):
        return float(a["value"]) - a["tol"], float(a["value"]) + a["tol"]


@register
class IsOpen(_Joint):
    direction = 1
    name, doc = "is_open", "a drawer or lid open at least `fraction` of its travel"
    args = (Arg("obj", "fixture"), Arg("fraction", "number", False, 0.8, 0, 1.0))
    phrasings = {"": ("open {obj}", "pull {obj} open", "open {obj} at least {fraction:pct} of the way")}
    measure = staticmethod(_is_open)
    why = "opening is a pull on the handle, not a pick-and-place"

    def words(self, a):
        return f"open {a['obj']}"

    def tightened(self, a):
        return {**a, "fraction": min(1.0, float(a["fraction"]) + 0.05)}

    def target(self, a, fixture):
        """A drawer all its travel out; a lid to the asked fraction and LID_SETTLE more, never past its limit."""
        lo, hi = (float(v) for v in fixture["limits"])
        if fixture.get("kind") == "drawer":
            return hi
        return min(hi, lo + float(a["fraction"]) * (hi - lo) + LID_SETTLE)

    def accepted(self, a, fixture):
        lo, hi = (float(v) for v in fixture["limits"])
        return lo + float(a["fraction"]) * (hi - lo), hi


@register
class IsClosed(_Joint):
    direction = -1
    name, doc = "is_closed", "a drawer or lid closed (open at most tol of its travel)"
    args = (Arg("obj", "fixture"), Arg("tol", "number", False, CLOSED_FRACTION, 0, 0.5))
    phrasings = {"": ("close {obj}", "shut {obj}", "push {obj} closed")}
    measure = staticmethod(_is_closed)
    why = "closing is a push on the drawer or the lid, not a pick-and-place"

    def words(self, a):
        return f"close {a['obj']}"

    def target(self, a, fixture):
        lo = float(fixture["limits"][0])
        return lo if fixture.get("kind") == "drawer" else lo - LID_CLOSE_PAST

    def accepted(self, a, fixture):
        lo, hi = (float(v) for v in fixture["limits"])
        return lo, lo + float(a["tol"]) * (hi - lo)


def joint_conflict(checks: Sequence[Mapping[str, Any]], obs: Obs) -> tuple[int, int] | None:
    """Two of the (normalised) checks that ask one joint for states no position of it meets together (open
    and closed, two values apart), as their indices; None when every joint's asks overlap. A check asks what
    its joint checks say (`joint_checks`: its own, an inside's state). Pairs suffice: intervals on one line
    that meet pairwise meet all together.
    Why: such a goal costs every attempt the loop gives it, and the model that wrote it (a swap of states, an
    'open it and close it' read as one end state) can fix it only when told which checks clash."""
    table = obs.get("articulated") or {}
    asks: dict[str, list[tuple[int, float, float]]] = {}
    for k, check in enumerate(checks):
        pred = REGISTRY.get(str(check.get("check")))
        if not isinstance(pred, _Articulated):
            continue
        for jc in pred.joint_checks(dict(check), obs):
            joint = REGISTRY.get(str(jc.get("check")))
            if isinstance(joint, _Joint) and jc.get("obj") in table:
                low, high = joint.accepted(normalize(jc)[0], table[jc["obj"]])
                asks.setdefault(str(jc["obj"]), []).append((k, low, high))
    for found in asks.values():
        for i, (k, lo_k, hi_k) in enumerate(found):
            for m, lo_m, hi_m in found[i + 1:]:
                if k != m and (hi_k < lo_m - 1e-9 or hi_m < lo_k - 1e-9):
                    return k, m
    return None


def _yaw_pieces(centre: float, period: float, tol: float) -> list[tuple[float, float]]:
    """The yaws in [-pi, pi] (where an observation's yaw lies) within `tol` of centre + k * period."""
    if period <= 0:
        return [(max(-math.pi, centre - tol), min(math.pi, centre + tol))]
    k = math.floor((-math.pi - tol - centre) / period)
    out = []
    while centre + k * period - tol <= math.pi:
        lo, hi = max(-math.pi, centre + k * period - tol), min(math.pi, centre + k * period + tol)
        if lo <= hi:
            out.append((lo, hi))
        k += 1
    return out


def yaw_conflict(checks: Sequence[Mapping[str, Any]], obs: Obs) -> tuple[int, int] | None:
    """Two of the (normalised) checks that ask one object for yaws no final yaw meets together (turned to 30
    degrees and to 60, a turn by 90 degrees and a yaw kept square), as their indices; None when every object's
    asks overlap. Each yaw check says which final yaws pass (`accepted_yaws`: within its tolerance of a centre,
    modulo a period: the object's symmetry, or a full turn for a turn from the start), as the measured yaw lies
    in [-pi, pi]. Pairs suffice for the contradictions a goal states (two asks that cannot hold at once).
    Why: as `joint_conflict`, such a goal costs every attempt the loop gives it."""
    asks: dict[str, list[tuple[int, list[tuple[float, float]]]]] = {}
    objects = obs.get("objects") or {}
    for k, check in enumerate(checks):
        accepted = getattr(REGISTRY.get(str(check.get("check"))), "accepted_yaws", None)
        if accepted is None or check.get("obj") not in objects:
            continue
        asks.setdefault(str(check["obj"]), []).append((k, _yaw_pieces(*accepted(dict(check), obs))))
    for found in asks.values():
        for i, (k, pieces_k) in enumerate(found):
            for m, pieces_m in found[i + 1:]:
                if not any(lo <= hi2 + 1e-9 and lo2 <= hi + 1e-9 for lo, hi in pieces_k for lo2, hi2 in pieces_m):
                    return k, m
    return None


def pose_conflict(checks: Sequence[Mapping[str, Any]], obs: Obs) -> tuple[tuple[int, int], str] | None:
    """The first two checks that ask one joint or one object's yaw for states no final state meets together,
    with what they clash over ("joint position", "yaw"); None when neither does (`joint_conflict`, then
    `yaw_conflict`, only as far as needed)."""
    for find, what in ((joint_conflict, "joint position"), (yaw_conflict, "yaw")):
        found = find(checks, obs)
        if found is not None:
            return found, what
    return None


# --- inside a container ----------------------------------------------------------------------------------------


def _interior(post: Obs, container: str) -> tuple[list[float], list[float], float, float | None]:
    """(floor centre, inner size x/y/depth, yaw, open fraction or None for the open box)."""
    if container == "box" and post.get("box"):
        box = post["box"]
        return [float(v) for v in box["position"]], [float(v) for v in box["size"]], 0.0, None
    f = _fixture(post, container)
    inner = f["interior"]
    return [float(v) for v in inner["center"]], [float(v) for v in inner["size"]], float(inner["yaw"]), \
        float(f["open_fraction"])


def _inside(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    o = _obj(post, a["obj"])
    centre, (ix, iy, depth), yaw, frac = _interior(post, a["container"])
    p = [float(v) for v in o["position"]]
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = p[0] - centre[0], p[1] - centre[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    hx, hy = half_extents_xy({**o, "yaw": float(o.get("yaw", 0.0)) - yaw})
    bottom = p[2] - float(o["size"][2]) / 2 - centre[2]
    tol = a["tol"]
    inside_xy = abs(lx) <= ix / 2 - hx + tol and abs(ly) <= iy / 2 - hy + tol
    low_enough = -tol <= bottom <= depth
    held = post.get("holding") == a["obj"]
    state = a["state"]
    closed = frac is not None and frac <= CLOSED_FRACTION
    state_ok = state == "any" or (frac is not None and (closed if state == "closed" else not closed))
    ok = inside_xy and low_enough and not held and state_ok
    detail = (f"{a['obj']} at ({lx:.4f}, {ly:.4f}) from the inside's centre (room +-{ix / 2 - hx:.4f}, "
              f"+-{iy / 2 - hy:.4f}); bottom {bottom:.4f} above its floor (depth {depth:.4f})")
    if frac is not None:
        detail += f"; {a['container']} open {frac:.2f}"
    if state != "any" and not state_ok:
        detail += f" (asked {state})"
    if held:
        detail += "; still held by the gripper"
    return ok, detail, {"local": [round(lx, 5), round(ly, 5)], "bottom": round(bottom, 5), "held": held,
                        "open_fraction": frac}


@register
class Inside(_Articulated):
    name, moves = "in_container", ("obj",)
    doc = "obj rests inside a drawer, a lidded box or the box; state open/closed/any"
    args = (Arg("obj", "object"), Arg("container", "fixture"),
            Arg("state", "axis", False, "any", axes=("any", "open", "closed")), tol_arg())
    phrasings = {"state=any": ("put {obj} in {container}", "place {obj} inside {container}"),
                 "state=closed": ("put {obj} in {container} and close it", "put {obj} inside {container}, then shut it"),
                 "state=open": ("put {obj} in {container} and leave it open",
                                "place {obj} inside {container}, keeping it open")}
    measure = staticmethod(_inside)
    why = "a drawer's or a lidded box's inside is reachable only once it is open"
    rest_is_joint = True  # the object set inside (a sub-goal), then the container's state (a joint move)

    def extra_problems(self, a):
        if a["container"] == "box" and a["state"] != "any":
            return ["check in_container: the box has no lid; its state can only be 'any'"]
        return []

    def joint_checks(self, a, obs):
        """A drawer's or lidded box's state asked with the inside: closed, or open (more than closed)."""
        if a["state"] == "any" or a["container"] not in (obs.get("articulated") or {}):
            return []
        if a["state"] == "closed":
            return [{"check": "is_closed", "obj": a["container"], "tol": CLOSED_FRACTION}]
        return [{"check": "is_open", "obj": a["container"], "fraction": min(1.0, 2 * CLOSED_FRACTION)}]

    def words(self, a):
        closed = {"closed": " and close it", "open": " and leave it open"}.get(a["state"], "")
        return f"put {a['obj']} in {a['container']}{closed}"


# --- yaw ------------------------------------------------------------------------------------------------------------


def _yaw_is(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    o = _obj(post, a["obj"])
    period = symmetry_of(o) if a.get("symmetry") is None else math.radians(a["symmetry"])
    off = _wrap(float(o["yaw"]) - a["yaw"], period)
    ok = abs(off) <= a["tol"] and post.get("holding") != a["obj"]
    return ok, (f"{a['obj']} yaw {float(o['yaw']):.4f} is {off:+.4f} rad from {a['yaw']:.4f} modulo "
                f"{period:.4f} (tol {a['tol']:.4f})"), {"off": round(off, 5), "period": round(period, 5)}


def _turned_by(a: dict[str, Any], pre: Obs, post: Obs) -> tuple[bool, str, dict[str, Any]]:
    before, after = float(_obj(pre, a["obj"])["yaw"]), float(_obj(post, a["obj"])["yaw"])
    turned = _wrap(after - before)
    off = _wrap(turned - a["angle"])
    ok = abs(off) <= a["tol"] and post.get("holding") != a["obj"]
    return ok, f"{a['obj']} turned {turned:+.4f} rad (asked {a['angle']:+.4f} +- {a['tol']:.4f})", \
        {"turned": round(turned, 5)}


@register
class YawIs(_Articulated):
    name, doc, moves = "yaw_is", "obj's yaw (rad) modulo its symmetry (cube: 90 deg) within tol", ("obj",)
    args = (Arg("obj", "object"), Arg("yaw", "number", low=-2 * math.pi, high=2 * math.pi, unit="rad"),
            Arg("tol", "number", False, YAW_TOL, 0, 0.5), Arg("symmetry", "number", False, None, 0, 360))
    phrasings = {"": ("turn {obj} to {yaw:deg}", "rotate {obj} to a yaw of {yaw:deg}")}
    measure = staticmethod(_yaw_is)
    why = "the solver places centres, not yaws: the turn is the skill's"

    def accepted_yaws(self, a: dict[str, Any], obs: Obs) -> tuple[float, float, float]:
        """(centre, period, tol): the final yaws that pass are those within tol of centre + k * period."""
        o = _obj(obs, a["obj"])
        return float(a["yaw"]), symmetry_of(o) if a.get("symmetry") is None else math.radians(a["symmetry"]), \
            float(a["tol"])

    def turn(self, a: dict[str, Any], obs: Obs) -> float | None:
        """The smallest turn (rad, + counter-clockwise) from the object's yaw now that meets the check, modulo
        its symmetry; None when it is met already. rvlab computes it, so the model never subtracts angles."""
        if self.measure(a, obs, obs)[0]:
            return None
        o = _obj(obs, a["obj"])
        period = symmetry_of(o) if a.get("symmetry") is None else math.radians(a["symmetry"])
        return round(-_wrap(float(o["yaw"]) - a["yaw"], period), 4)

    def words(self, a):
        return f"turn {a['obj']} to {math.degrees(a['yaw']):.0f} degrees"


@register
class TurnedBy(_Articulated):
    name, doc, moves = "turned_by", "obj turned by angle (rad, + counter-clockwise) from its start", ("obj",)
    args = (Arg("obj", "object"), Arg("angle", "number", low=-math.pi, high=math.pi, unit="rad"),
            Arg("tol", "number", False, YAW_TOL, 0, 0.5))
    measure = staticmethod(_turned_by)
    phrasings = {"": ("turn {obj} by {angle:deg}", "rotate {obj} {angle:deg} from where it is")}
    why = "the solver places centres, not yaws: the turn is the skill's"

    def accepted_yaws(self, a: dict[str, Any], obs: Obs) -> tuple[float, float, float]:
        """(centre, period, tol): the final yaws that pass, from the object's yaw at the start (`obs`)."""
        return float(_obj(obs, a["obj"])["yaw"]) + float(a["angle"]), 2 * math.pi, float(a["tol"])

    def turn(self, a: dict[str, Any], obs: Obs) -> float | None:
        """The turn from the object's yaw at the start of the task: the check's angle; None when the check passes
        with no turn at all (its angle within its tolerance, judged as the check judges it, float for float)."""
        return None if self.measure(a, obs, obs)[0] else round(float(a["angle"]), 4)

    def words(self, a):
        return f"turn {a['obj']} by {math.degrees(a['angle']):.0f} degrees"
