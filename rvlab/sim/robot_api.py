"""The robot API that skills call: validated arguments, plain-data results, metered simulated time.

It accepts the reference system's calls unchanged (its published skills and prompts use them). Every error
message says what was wrong and what is allowed, because the reader is usually an LLM fixing its own code.
The sandbox forwards calls here by name through `call()`; only names in `METHODS` are reachable.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from rvlab.sim.motion import Unreachable
from rvlab.sim.panda import MAX_WIDTH
from rvlab.sim.world import DT, World

MAX_LOG_LINE = 500
MAX_STEPS = 5000  # ~21 s of simulated time per gripper/wait call


class RobotAPIError(ValueError):
    """A call with bad arguments; the message is meant for the skill's author."""


class SimBudgetExceeded(RuntimeError):
    """The attempt used up its simulated-time budget."""


def _number(value: Any, name: str, lo: float | None = None, hi: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RobotAPIError(f"{name} must be a number, got {type(value).__name__} {value!r:.60}")
    value = float(value)
    if not math.isfinite(value):
        raise RobotAPIError(f"{name} must be a finite number, got {value}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise RobotAPIError(f"{name} = {value:g} is out of range; allowed {lo:g} .. {hi:g}")
    return value


def _steps(value: Any, name: str, lo: int, hi: int) -> int:
    number = _number(value, name)
    if number != int(number):
        raise RobotAPIError(f"{name} must be a whole number of simulation steps (240 per second), got {value!r}")
    if not lo <= number <= hi:
        raise RobotAPIError(f"{name} = {int(number)} is out of range; allowed {lo} .. {hi} (240 steps = 1 s)")
    return int(number)


def _xyz(value: Any, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__") or len(value) != 3:
        raise RobotAPIError(f"{name} must be a list of three numbers [x, y, z] in metres, got {value!r:.80}")
    return np.array([_number(v, f"{name}[{i}]") for i, v in enumerate(value)])


class RobotAPI:
    """One robot, one world. The sandbox's parent process owns it; skills only see its methods by proxy."""

    METHODS = ("move_ee", "open_gripper", "close_gripper", "wait", "get_object_position", "get_object_pose",
               "list_objects", "get_ee_position", "get_gripper_width", "get_box_position", "get_observation", "log")
    FIXTURE_METHODS = ("move_ee_linear", "get_handle_pose", "get_joint_state", "list_fixtures")
    """Offered only in a scene with a drawer, a lidded box or an object too wide to grasp (`needs_fixture_api`),
    so the method list of every other scene, and every message quoting it, stays as it was. There is no
    method that sets a joint: a drawer moves only because the hand pulled it."""

    def __init__(self, world: World, on_log: Callable[[str], None] | None = None) -> None:
        self.world = world
        if needs_fixture_api(world):
            self.METHODS = RobotAPI.METHODS + RobotAPI.FIXTURE_METHODS
        self.logs: list[str] = []
        self.on_log = on_log
        self._budget_end: int | None = None
        self._start_steps = world.steps
        self.last_move = None  # the last MoveOutcome (benchmarks read the exact error from it)

    # --- attempt bookkeeping -----------------------------------------------------------------------------

    def begin_attempt(self, sim_budget_s: float | None = None) -> None:
        """Start metering simulated time (and clear the log) for one attempt."""
        self.logs = []
        self._start_steps = self.world.steps
        self._budget_end = None if sim_budget_s is None else self.world.steps + round(sim_budget_s / DT)

    @property
    def sim_time_s(self) -> float:
        """Simulated seconds used since `begin_attempt`."""
        return (self.world.steps - self._start_steps) * DT

    def _remaining_s(self) -> float:
        if self._budget_end is None:
            return math.inf
        remaining = (self._budget_end - self.world.steps) * DT
        if remaining <= 0:
            raise SimBudgetExceeded(f"the attempt used its simulated-time budget of "
                                    f"{(self._budget_end - self._start_steps) * DT:.0f} s")
        return remaining

    def _bounded_steps(self, steps: int) -> int:
        remaining = self._remaining_s()
        return steps if math.isinf(remaining) else min(steps, max(1, int(remaining / DT)))

    def call(self, method: str, args: list | tuple = (), kwargs: dict | None = None) -> Any:
        """Dispatch one forwarded call; only allowlisted names, plain data in and out."""
        if method not in self.METHODS:
            raise RobotAPIError(f"robot has no method {method!r}; methods are: {', '.join(self.METHODS)}")
        return getattr(self, method)(*args, **(kwargs or {}))

    def _log(self, text: str) -> None:
        self.logs.append(text)
        if self.on_log is not None:
            self.on_log(text)

    def _object(self, name: Any) -> str:
        names = self.world.all_names
        if not isinstance(name, str) or name not in names:
            raise RobotAPIError(f"unknown object {name!r}; objects are {', '.join(names)}")
        return name

    # --- motion ------------------------------------------------------------------------------------------

    def move_ee(self, target_xyz: Any, pos_tolerance: Any = 0.02, timeout_s: Any = 10.0, yaw: Any = None) -> bool:
        """Move the grasp point in a straight line to target_xyz (gripper down); True when within tolerance."""
        target = _xyz(target_xyz, "move_ee target_xyz")
        tol = _number(pos_tolerance, "move_ee pos_tolerance", 0.0001, 0.2)
        timeout = _number(timeout_s, "move_ee timeout_s", 0.01, 60.0)
        yaw_value = None if yaw is None else _number(yaw, "move_ee yaw (radians)", -2 * math.pi, 2 * math.pi)
        timeout = min(timeout, self._remaining_s())
        try:
            outcome = self.world.panda.move_ee(target, yaw_value, tol, timeout)
            self.last_move = outcome
        except Unreachable as exc:
            self.last_move = None
            self._log(f"move_ee({_fmt(target)}) failed: unreachable: {exc}")
            return False
        if not outcome.ok:
            self._log(f"move_ee({_fmt(target)}) failed: {outcome.reason}")
        self._remaining_s()
        return outcome.ok

    def move_ee_linear(self, target_xyz: Any, max_force: Any = 30.0, yaw: Any = None, speed: Any = 0.1,
                       timeout_s: Any = 10.0) -> dict[str, Any]:
        """Move the grasp point in a straight line (gripper down) at up to `speed` m/s, for pushing and pulling:
        it stops where it is when the contact force on the arm passes `max_force` newtons or the arm is held
        back. What the fingers hold at the start (a handle) is not counted as contact."""
        target = _xyz(target_xyz, "move_ee_linear target_xyz")
        force = _number(max_force, "move_ee_linear max_force (newtons)", 1.0, 200.0)
        max_speed = _number(speed, "move_ee_linear speed (m/s)", 0.01, 0.5)
        yaw_value = None if yaw is None else _number(yaw, "move_ee_linear yaw (radians)", -2 * math.pi, 2 * math.pi)
        timeout = min(_number(timeout_s, "move_ee_linear timeout_s", 0.01, 60.0), self._remaining_s())
        try:
            out = self.world.panda.move_linear(target, yaw_value, force, timeout, max_speed)
        except Unreachable as exc:
            self._log(f"move_ee_linear({_fmt(target)}) failed: unreachable: {exc}")
            return {"reached": False, "stopped": "unreachable", "contact": False, "peak_force_n": 0.0,
                    "position": self.get_ee_position()}
        if not out.reached:
            self._log(f"move_ee_linear({_fmt(target)}) stopped: {out.stopped} "
                      f"({out.error_m * 1000:.0f} mm from the target, peak force {out.peak_force_n:.1f} N)")
        self._remaining_s()
        return {"reached": out.reached, "stopped": out.stopped, "contact": out.contact,
                "peak_force_n": out.peak_force_n, "position": self.get_ee_position()}

    def open_gripper(self, width: Any = 0.08, steps: Any = 120) -> None:
        """Open (or set) the fingers to `width` metres (0 .. 0.08); runs at least `steps` steps."""
        w = _number(width, "open_gripper width", 0.0, 0.08)
        n = self._bounded_steps(_steps(steps, "open_gripper steps", 1, MAX_STEPS))
        self.world.panda.move_fingers(w, n)
        self._remaining_s()

    def close_gripper(self, steps: Any = 200) -> bool:
        """Close until both fingers touch something (or fully closed); True when an object is held."""
        n = self._bounded_steps(_steps(steps, "close_gripper steps", 1, MAX_STEPS))
        held = self.world.panda.close_until_contact(n)
        if not held:
            self._log("close_gripper: nothing held (no contact on both fingers)")
        return held

    def wait(self, steps: Any = 30) -> None:
        n = _steps(steps, "wait steps", 0, MAX_STEPS)
        if n:
            self.world.step(self._bounded_steps(n))

    # --- perception --------------------------------------------------------------------------------------

    def get_object_position(self, name: Any) -> list[float]:
        pos, _ = self.world.object_pose(self._object(name))
        return [round(v, 6) for v in pos]

    def get_object_pose(self, name: Any) -> dict[str, Any]:
        pos, yaw = self.world.object_pose(self._object(name))
        return {"position": [round(v, 6) for v in pos], "yaw": round(yaw, 5)}

    def list_objects(self) -> list[str]:
        return self.world.all_names

    def get_ee_position(self) -> list[float]:
        return [round(v, 6) for v in self.world.panda.ee_pose()[0]]

    def get_gripper_width(self) -> float:
        return round(self.world.panda.gripper_width(), 6)

    def get_box_position(self) -> list[float]:
        if self.world.scene.box is None:
            raise RobotAPIError(f"scene {self.world.scene.name!r} has no box; objects are "
                                f"{', '.join(self.world.all_names)}")
        return self.world.box_position()

    def _fixture(self, name: Any) -> str:
        names = list(self.world.fixtures.items) if self.world.fixtures is not None else []
        if not isinstance(name, str) or name not in names:
            raise RobotAPIError(f"unknown drawer or lidded box {name!r}; they are {', '.join(names) or '(none)'}")
        return name

    def list_fixtures(self) -> list[str]:
        """The drawers and lidded boxes (their names are also their joints' owners)."""
        return list(self.world.fixtures.items) if self.world.fixtures is not None else []

    def get_handle_pose(self, name: Any) -> dict[str, Any]:
        """Where to grasp: a drawer's handle centre (pull along `pull_direction`), or a lid's handle (it turns
        about `hinge`, a point on the axis, which runs across the box; the lid opens towards `pull_direction`
        turned up)."""
        key = self._fixture(name)
        fixtures = self.world.fixtures
        assert fixtures is not None  # _fixture found the name
        pos, yaw = fixtures.handle_pose(key)
        outward = [round(-math.cos(yaw), 6), round(-math.sin(yaw), 6), 0.0]
        out: dict[str, Any] = {"position": [round(v, 6) for v in pos], "yaw": round(yaw, 5),
                               "pull_direction": outward}
        hinge = fixtures.hinge(key)
        if hinge is not None:
            out["hinge"] = hinge
        return out

    def get_joint_state(self, name: Any) -> dict[str, Any]:
        """A drawer's travel (m) or a lid's angle (rad), its limits and how far open it is (0 closed .. 1)."""
        key = self._fixture(name)
        fixtures = self.world.fixtures
        assert fixtures is not None  # _fixture found the name
        return {"position": round(fixtures.joint(key), 6), "limits": list(fixtures.items[key].spec.limits),
                "open_fraction": round(fixtures.open_fraction(key), 4)}

    def get_observation(self) -> dict[str, Any]:
        return self.world.observation()

    def log(self, msg: Any = "") -> None:
        text = msg if isinstance(msg, str) else repr(msg)
        self._log(text[:MAX_LOG_LINE] + (" ..." if len(text) > MAX_LOG_LINE else ""))


FIXTURE_API_TEXT = """\
- robot.list_fixtures() -> names of the drawers and lidded boxes; robot.get_joint_state(name) -> {"position" (a drawer: metres pulled out; a lid: radians open), "limits", "open_fraction" (0 closed .. 1)}; robot.get_observation()["articulated"][name] holds the same and "kind" ("drawer" or "lid_box"), "interior" {"center" (its floor), "size"}
- robot.get_handle_pose(name) -> {"position" [x, y, z] of the handle, "yaw", "pull_direction" [dx, dy, 0] (a drawer slides out along it; a lid opens up and back, away from it), "hinge" [x, y, z] (a lid's: it turns about a line through this point across the box)}
- robot.move_ee_linear(target_xyz, max_force=30.0, yaw=None, speed=0.1) -> {"reached", "stopped", "contact", "peak_force_n", "position"}: a slow straight line that stops where it is on a force over max_force newtons or when held back: for pushing and pulling
- grasp a handle: robot.open_gripper(0.08), move_ee 10 cm above its position, then down to it (a lid's: 1.5 cm above it), both with yaw=its yaw, then robot.close_gripper(); let go: robot.open_gripper(0.08), then move_ee 8 cm up
- a held drawer handle: move_ee_linear(position + d * pull_direction) pulls the drawer out d metres; position - d * pull_direction pushes it in d metres
- a held lid handle moves on a circle about the hinge line: take g = robot.get_ee_position(), u = pull_direction, r = math.hypot(s, g[2] - hinge[2]) and a0 = math.atan2(g[2] - hinge[2], s), where s = (g[0] - hinge[0]) * u[0] + (g[1] - hinge[1]) * u[1]; the grasp point at angle a is [hinge[0] + r * math.cos(a) * u[0], hinge[1] + r * math.cos(a) * u[1], hinge[2] + r * math.sin(a)]; carry it there with one move_ee_linear(..., speed=0.2, max_force=80) per 10 degrees (slower, the lid slips out of the fingers), a from a0 to a0 + the angle to open (a0 - the angle to close)
- push an object too wide to grasp along a unit direction [dx, dy]: robot.open_gripper(0.04) with yaw = math.atan2(dy, dx) taken into -pi/2 .. pi/2 (add or subtract math.pi; the fingers then lie across the push); move_ee above, then down to its centre - (half its size along the push + 0.04) * [dx, dy] at half its height (at most 0.03); move_ee_linear along [dx, dy] by the distance + 0.03 with max_force=40; move back 2 cm and up
- the fingers open 8 cm: a wider object can only be pushed; no method sets a joint, a drawer moves when the hand pulls it"""
"""The prompt's lines for `FIXTURE_METHODS`, for a prompt to add in a scene that offers them (`needs_fixture_api`):
kept here beside the methods, and out of the fixed API text every other scene's recorded prompts hold."""


def needs_fixture_api(world: World) -> bool:
    """A scene with a drawer or lidded box, or with an object too wide for the open fingers (only pushed)."""
    return bool(world.scene.fixtures) or any(
        o.shape == "box" and min(o.size[0], o.size[1]) > MAX_WIDTH for o in world.scene.objects)


def _fmt(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.3f}" for x in v) + "]"
