"""`rvlab bench motion`: accuracy and speed of the simulated Panda, as figures (not a timed test).

Each trial lays the scene out from its own seed, picks one cube and places it on a random free spot; a
four-cube tower at the end shows the grasp and the physics hold a stack. Then, on seeded layouts of the
workshop scene (one per trial, at most `MAX_FIXTURE_TRIALS`), the reference motions (rvlab.sim.reference_motions,
robot API calls only) open and close the drawer and the lid and push the wide block 10 cm: success over the
seeds, simulated time and final error.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import sys
import time
from typing import Any

from rvlab.config import Settings
from rvlab.sim import reference_motions as rm
from rvlab.sim.manipulation import pick_and_place
from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.world import World


def _percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50": math.nan, "p95": math.nan, "max": math.nan}
    ordered = sorted(values)
    p95 = ordered[min(len(ordered) - 1, math.ceil(0.95 * len(ordered)) - 1)]
    return {"p50": round(statistics.median(ordered), 3), "p95": round(p95, 3), "max": round(ordered[-1], 3)}


def _free_target(world: World, rng: random.Random, moving: str) -> tuple[float, float]:
    obs = world.observation()
    others = [o["position"][:2] for n, o in obs["objects"].items() if n != moving]
    if obs["box"] is not None:
        others.append(obs["box"]["position"][:2])
    for _ in range(1000):
        xy = (rng.uniform(0.35, 0.65), rng.uniform(-0.3, 0.3))
        clear = all(math.dist(xy, o) > 0.09 for o in others)
        if obs["box"] is not None:
            clear = clear and math.dist(xy, obs["box"]["position"][:2]) > 0.16
        if clear:
            return xy
    raise RuntimeError("no free target found")


def _tower(world: World, api: RobotAPI) -> bool:
    world.relayout(None)
    names = world.object_names[:4]
    base_xy = (0.35, -0.1)  # clear of every object of the fixed layout
    z = 0.0
    for name in names:
        size = world.observation()["objects"][name]["size"][2]
        outcome = pick_and_place(api, name, base_xy, z + size / 2)
        if not outcome.placed:
            return False
        z += size
    world.step(480)  # two seconds: does it stay up?
    obs = world.observation()["objects"]
    top = obs[names[-1]]["position"]
    return abs(top[2] - (z - 0.025)) < 0.005 and all(
        math.dist(obs[n]["position"][:2], base_xy) < 0.01 for n in names)


MAX_FIXTURE_TRIALS = 10
FIXTURE_SCENE = "workshop"
PUSH_DISTANCE = 0.10  # m
PUSH_TOLERANCE = 0.015  # m from the spot the block was pushed to
PUSH_LAYOUT_TRIES = 10  # seeded layouts tried per trial for one where the block has a clear side



def _push_direction(world: World, name: str) -> tuple[float, float] | None:
    """A direction square to one of the object's faces (a face pushed flat does not turn it) along which `name`
    can slide PUSH_DISTANCE and stay in reach, clear of everything else
    (and with room behind it for the fingers)."""
    scene = world.scene
    obs = world.observation()
    me = scene.object(name)
    x, y, _ = obs["objects"][name]["position"]
    yaw = obs["objects"][name]["yaw"]
    directions = [(math.cos(yaw + k * math.pi / 2), math.sin(yaw + k * math.pi / 2)) for k in range(4)]
    others = [(*obs["objects"][o.name]["position"][:2], o.footprint_radius) for o in scene.objects if o.name != name]
    others += [(*f.footprint_centre(), f.footprint_radius) for f in scene.fixtures]
    for dx, dy in directions:
        # where the block passes and ends (its footprint), and where the fingers start behind it
        spots = [(x + dx * t, y + dy * t, me.footprint_radius) for t in (PUSH_DISTANCE / 2, PUSH_DISTANCE)]
        back = max(me.size[0], me.size[1]) / 2 + rm.PUSH_GAP + rm.FINGER_HALF
        spots.append((x - dx * back, y - dy * back, 0.045))  # the open fingers span 8 cm across the push
        if not all(0.3 <= px <= 0.7 and -0.38 <= py <= 0.38 for px, py, _ in spots):
            continue
        if all(math.hypot(px - ox, py - oy) > pr + r for px, py, pr in spots for ox, oy, r in others):
            return (dx, dy)
    return None


MOTIONS = (("drawer_open", rm.open_drawer, "drawer"), ("drawer_close", rm.close_drawer, "drawer"),
           ("lid_open", rm.open_lid, "chest"), ("lid_close", rm.close_lid, "chest"))
"""The workshop's fixtures, each opened then closed by its reference motion."""


def run_fixture_bench(trials: int, speed: float, seed: int = 0) -> dict[str, Any]:
    """Drawer open/close, lid open/close and a push, one trial per seeded workshop layout."""
    world = World(FIXTURE_SCENE, speed=speed)
    api = RobotAPI(world)
    figures: dict[str, list] = {k: [] for k in ("drawer_open", "drawer_close", "lid_open", "lid_close")}
    times: dict[str, list[float]] = {k: [] for k in (*figures, "push")}
    push_errors: list[float] = []
    pushed = 0
    for trial in range(trials):
        world.relayout(seed * 100_000 + trial)
        for key, motion, name in MOTIONS:
            s0 = world.sim_time
            figures[key].append(motion(api, name))
            times[key].append(world.sim_time - s0)
        direction = _push_direction(world, "block")
        for extra in range(1, PUSH_LAYOUT_TRIES):  # a crowded layout leaves the block no clear side: take the next
            if direction is not None:
                break
            world.relayout(seed * 100_000 + trial + extra * 10_000)
            direction = _push_direction(world, "block")
        if direction is None:
            continue
        s0 = world.sim_time
        out = rm.push_object(api, "block", direction, PUSH_DISTANCE)
        times["push"].append(world.sim_time - s0)
        push_errors.append(out.error_m * 1000)
        pushed += out.error_m <= PUSH_TOLERANCE
    world.close()

    def summary(key: str) -> dict[str, Any]:
        outcomes = figures[key]
        return {"success_rate": round(sum(o.ok for o in outcomes) / len(outcomes), 4) if outcomes else 0.0,
                "open_fraction": _percentiles([o.open_fraction for o in outcomes]),
                "sim_s": round(statistics.median(times[key]), 3) if times[key] else 0.0}

    return {
        "fixture_trials": trials,
        **{key: summary(key) for key in figures},
        "push": {"trials": len(push_errors),
                 "success_rate": round(pushed / len(push_errors), 4) if push_errors else 0.0,
                 "error_mm": _percentiles(push_errors),
                 "sim_s": round(statistics.median(times["push"]), 3) if times["push"] else 0.0},
    }


def run_motion_bench(trials: int, speed: float, seed: int = 0, progress=None,
                     fixture_trials: int | None = None) -> dict[str, Any]:
    """The pick-and-place figures over `trials` layouts, then the fixtures' over `fixture_trials` (by default
    one per trial, at most MAX_FIXTURE_TRIALS)."""
    world = World("tabletop", speed=speed)
    api = RobotAPI(world)
    rng = random.Random(seed)
    picks = places = 0
    ee_errors: list[float] = []
    place_errors: list[float] = []
    sim_times: list[float] = []
    wall_times: list[float] = []
    total_sim = total_wall = 0.0
    for trial in range(trials):
        world.relayout(seed * 100_000 + trial)
        name = rng.choice(world.object_names)
        target = _free_target(world, rng, name)
        s0, w0 = world.sim_time, time.perf_counter()
        outcome = pick_and_place(api, name, target)
        sim_s, wall_s = world.sim_time - s0, time.perf_counter() - w0
        total_sim += sim_s
        total_wall += wall_s
        sim_times.append(sim_s)
        wall_times.append(wall_s)
        picks += outcome.picked
        places += outcome.placed
        ee_errors += [e * 1000 for e in outcome.ee_errors_m]
        if outcome.picked:
            place_errors.append(outcome.place_error_m * 1000)
        if progress:
            progress(trial + 1, trials)
    w0 = time.perf_counter()
    s0 = world.sim_time
    tower_ok = _tower(world, api)
    total_sim += world.sim_time - s0
    total_wall += time.perf_counter() - w0
    result = {
        "trials": trials,
        "speed": speed,
        "pick_success_rate": round(picks / trials, 4) if trials else 0.0,
        "place_success_rate": round(places / trials, 4) if trials else 0.0,
        "ee_error_mm": _percentiles(ee_errors),
        "place_error_mm": _percentiles(place_errors),
        "tower_height_ok": tower_ok,
        "joint_limit_violations": world.panda.control.limit_violations,
        "real_time_factor": round(total_sim / total_wall, 1) if total_wall else 0.0,
        "pick_place_sim_s": round(statistics.median(sim_times), 3) if sim_times else 0.0,
        "pick_place_wall_s": round(statistics.median(wall_times), 3) if wall_times else 0.0,
    }
    world.close()
    n = max(1, min(trials, MAX_FIXTURE_TRIALS)) if fixture_trials is None else fixture_trials
    if n:
        result.update(run_fixture_bench(n, speed, seed))
    return result


def cmd_bench_motion(args: argparse.Namespace, settings: Settings) -> int:
    from rvlab.usage import UsageError

    if args.trials < 1:
        raise UsageError("--trials must be at least 1")
    speed = settings.sim.speed if args.speed is None else args.speed
    if not 0 < speed <= 1:
        raise UsageError(f"--speed {speed} must be in (0, 1]")

    def progress(done: int, total: int) -> None:
        if sys.stderr.isatty() or done == total or done % 10 == 0:
            print(f"\rbench motion: trial {done}/{total}", end="" if done < total else "\n", file=sys.stderr,
                  flush=True)

    result = run_motion_bench(args.trials, speed, args.seed, progress)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:24} {value}")
    return 0
