"""A task's declared starting setup, brought about in physics before its first attempt.

Why: a task can need a start the scene file does not have. Closing a drawer is only a task once the drawer is
open, and with `loop.scene_reset = per_attempt` every task starts from the scene file's state, where every
fixture is closed; so a close task was never offered on its own and the close primitives could not be learned
as skills. A task may therefore declare `start` (data: `{"open": [fixture, ...]}`), and rvlab brings it about
the honest way: the arm itself opens each fixture through the robot API (`rvlab.sim.reference_motions`, the
same calls a skill could make; nothing sets a joint), goes back to its ready pose, and the world keeps that
state as the task's start (`World.keep_as_start`), so every attempt of the task is reset to it and the next
task starts from the scene file again (`World.clear_start`).

What is in `start` is the task's, not the skill's: the skill is judged from that start (its `pre`), exactly
as a task from the scene file is judged from the file's state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

if TYPE_CHECKING:
    from rvlab.sim.world import World

__all__ = ["START_KINDS", "StartFailed", "bring_about", "parse_start", "start_problems"]

START_KINDS = ("open",)
"""What a start may ask for: `open`, fixtures opened by the hand (a drawer its whole travel, a lid to where
it stays open)."""
OPENED_ENOUGH = 0.5  # the open fraction below which a setup counts as failed (a task would start nearly closed)


class StartFailed(RuntimeError):
    """The arm could not bring the declared start about (the message names the fixture and how far it got)."""


def parse_start(data: Any) -> dict[str, list[str]]:
    """A start as written (a proposal's `start`, JSON) -> {kind: [names]}; a one-line ValueError naming the
    field and what is allowed otherwise. Empty (None, {}) is no start."""
    if not data:
        return {}
    if not isinstance(data, Mapping):
        raise ValueError(f"start must be an object like {{\"open\": [\"drawer\"]}}, got {type(data).__name__}")
    unknown = [k for k in data if k not in START_KINDS]
    if unknown:
        raise ValueError(f"start.{unknown[0]} is not a starting setup; allowed: {', '.join(START_KINDS)}")
    out: dict[str, list[str]] = {}
    for kind, names in data.items():
        if not isinstance(names, (list, tuple)) or not all(isinstance(n, str) for n in names):
            raise ValueError(f"start.{kind} must be a list of fixture names, got {names!r:.60}")
        if names:
            out[kind] = list(dict.fromkeys(names))
    return out


def start_problems(data: Any, observation: Mapping[str, Any]) -> list[str]:
    """What is wrong with a start for this scene: its shape, or a name that is no fixture of it."""
    try:
        start = parse_start(data)
    except ValueError as exc:
        return [str(exc)]
    fixtures = observation.get("articulated") or {}
    return [f"start.{kind}: {name!r} is no drawer or lidded box of this scene; they are "
            f"{', '.join(fixtures) or '(none)'}" for kind, names in start.items() for name in names
            if name not in fixtures]


def bring_about(world: "World", data: Any) -> dict[str, float]:
    """Open what `data` asks with the arm, from the world's state now, return the arm to its ready pose and keep
    the result as the task's start (`World.keep_as_start`). Returns each fixture's open fraction; raises
    StartFailed (the world is then back where it was) when one could not be opened."""
    from rvlab.sim import reference_motions as rm  # here: parsing a start (a proposal's) needs no physics
    from rvlab.sim.kinematics import READY_Q
    from rvlab.sim.robot_api import RobotAPI

    start = parse_start(data)
    if not start:
        return {}
    problems = start_problems(start, world.observation())
    if problems:
        raise StartFailed(problems[0])
    before = world.snapshot()
    api = RobotAPI(world)
    reached: dict[str, float] = {}
    for name in start.get("open", []):
        kind = world.observation()["articulated"][name]["kind"]
        outcome = rm.open_drawer(api, name) if kind == "drawer" else rm.open_lid(api, name)
        reached[name] = outcome.open_fraction
        if outcome.open_fraction < OPENED_ENOUGH:
            world.restore(before)
            world.discard(before)
            raise StartFailed(f"the arm opened {name} only {outcome.open_fraction:.0%} of its travel "
                              f"(a task's start needs {OPENED_ENOUGH:.0%})")
    ready, _ = world.panda.kin.forward(READY_Q)
    api.open_gripper(0.08)
    api.move_ee([float(v) for v in ready], pos_tolerance=0.005)
    api.wait(60)
    world.discard(before)
    world.keep_as_start()
    return reached
