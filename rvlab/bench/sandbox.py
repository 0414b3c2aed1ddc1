"""`rvlab bench sandbox`: what the sandbox costs.

Figures (milliseconds): worker cold start (spawn to ready), warm start (run() to the skill's first robot
call reaching the parent, with a warm worker), a whole trivial attempt, the round trip of one robot call
through the pipe and its overhead over calling the API in-process (target <= 0.2 ms), and the time from
wall-limit expiry (and from stop()) to a restored world (target < 1 s).
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time
from typing import Any, Callable

from rvlab.config import SandboxSettings, Settings

TARGET_CALL_OVERHEAD_MS = 0.2
TARGET_KILL_TO_RESTORED_MS = 1000.0
TARGET_WARM_START_MS = 100.0

TRIVIAL = "def run(robot):\n    return robot.get_ee_position() is not None\n"
CALLS = """
def run(robot, n=1000):
    for i in range(n):
        robot.get_ee_position()
    return True
"""
RUNAWAY = """
def run(robot):
    robot.move_ee([0.4, 0.1, 0.3])
    while True:
        robot.get_ee_position()
"""


def _stats(values: list[float]) -> dict[str, float]:
    values = sorted(values)
    return {"p50": round(statistics.median(values), 3), "min": round(values[0], 3), "max": round(values[-1], 3)}


class _FirstCall:
    """Wraps the robot API to note when the first forwarded call arrives."""

    def __init__(self, factory: Callable[[Any], Any]):
        self.factory = factory
        self.first: float | None = None

    def __call__(self, world: Any) -> Any:
        api = self.factory(world)
        original = api.call
        bench = self

        def call(method: str, args: Any = (), kwargs: Any = None) -> Any:
            if bench.first is None:
                bench.first = time.perf_counter()
            return original(method, args, kwargs)

        api.call = call
        return api


def bench_cold_start(limits: Any, n: int) -> list[float]:
    from rvlab.sandbox.process import WorkerProcess

    out = []
    for _ in range(n):
        t = time.perf_counter()
        worker = WorkerProcess(limits)
        ok = worker.wait_ready()
        out.append((time.perf_counter() - t) * 1000)
        worker.kill()
        if not ok:
            raise RuntimeError("the sandbox worker did not start")
    return out


def run_bench(settings: SandboxSettings | None = None, repeats: int = 5, calls: int = 2000,
              scene: str = "tabletop", settle_s: float = 0.25) -> dict[str, Any]:
    """Measure everything once; `settle_s` is the pause that lets the spare worker boot between attempts."""
    from rvlab.sandbox.process import WorkerLimits
    from rvlab.sandbox.runner import SandboxRunner
    from rvlab.sim.robot_api import RobotAPI
    from rvlab.sim.world import World

    settings = settings or SandboxSettings()
    limits = WorkerLimits(memory_mb=settings.memory_limit_mb, cpu_s=settings.cpu_limit_s)
    cold = bench_cold_start(limits, repeats)
    world = World(scene)
    probe = _FirstCall(RobotAPI)
    runner = SandboxRunner(world, settings, robot_api_factory=probe)
    try:
        warm, attempt = [], []
        for _ in range(repeats):
            time.sleep(settle_s)  # let the spare worker finish booting, as between LLM turns
            probe.first = None
            t = time.perf_counter()
            result = runner.run(TRIVIAL)
            attempt.append((time.perf_counter() - t) * 1000)
            if not result.ok or probe.first is None:
                raise RuntimeError(f"trivial attempt failed: {result.error}")
            warm.append((probe.first - t) * 1000)

        api = RobotAPI(world)
        t = time.perf_counter()
        for _ in range(calls):
            api.call("get_ee_position", [], {})
        direct_ms = (time.perf_counter() - t) * 1000 / calls

        round_trip = []
        rounds = max(1, repeats // 2)
        for _ in range(rounds):
            time.sleep(settle_s)
            empty = runner.run(CALLS, {"n": 0})
            time.sleep(settle_s)
            full = runner.run(CALLS, {"n": calls})
            if not (empty.ok and full.ok):
                raise RuntimeError(f"call benchmark failed: {empty.error or full.error}")
            round_trip.append((full.wall_time_s - empty.wall_time_s) * 1000 / calls)

        kill, stop = [], []
        reference = world.exact_state()
        for _ in range(rounds):
            result = runner.run(RUNAWAY, timeout_s=0.5)
            if result.ended != "wall_timeout" or world.exact_state() != reference:
                raise RuntimeError(f"wall-limit run ended {result.ended}, restored={result.restored}")
            kill.append((runner.timings["restored"] - runner.timings["deadline"]) * 1000)

            stopped_at: list[float] = []

            def stopper() -> None:
                time.sleep(0.3)
                stopped_at.append(time.perf_counter())
                runner.stop()

            thread = threading.Thread(target=stopper)
            thread.start()
            result = runner.run(RUNAWAY, timeout_s=10)
            thread.join()
            if result.ended != "stopped" or world.exact_state() != reference:
                raise RuntimeError(f"stopped run ended {result.ended}")
            stop.append((runner.timings["restored"] - stopped_at[0]) * 1000)
    finally:
        runner.close()
        world.close()

    rt = statistics.median(round_trip)
    report = {
        "cold_start_ms": _stats(cold),
        "warm_start_ms": _stats(warm),
        "trivial_attempt_ms": _stats(attempt),
        "robot_call_round_trip_ms": round(rt, 4),
        "robot_call_direct_ms": round(direct_ms, 4),
        "robot_call_overhead_ms": round(max(0.0, rt - direct_ms), 4),
        "wall_limit_to_restored_ms": _stats(kill),
        "stop_to_restored_ms": _stats(stop),
        "calls_per_measurement": calls,
        "targets": {
            "robot_call_overhead_ms": TARGET_CALL_OVERHEAD_MS,
            "wall_limit_to_restored_ms": TARGET_KILL_TO_RESTORED_MS,
            "warm_start_ms": TARGET_WARM_START_MS,
        },
    }
    report["meets_targets"] = (
        report["robot_call_overhead_ms"] <= TARGET_CALL_OVERHEAD_MS
        and report["wall_limit_to_restored_ms"]["max"] < TARGET_KILL_TO_RESTORED_MS
        and report["warm_start_ms"]["p50"] < TARGET_WARM_START_MS
    )
    return report


def format_report(report: dict[str, Any]) -> str:
    def s(key: str) -> str:
        v = report[key]
        return f"p50 {v['p50']:.1f}  min {v['min']:.1f}  max {v['max']:.1f}"

    lines = [
        f"worker cold start          {s('cold_start_ms')} ms",
        f"warm start (first call)    {s('warm_start_ms')} ms   (target < {TARGET_WARM_START_MS:g})",
        f"trivial attempt            {s('trivial_attempt_ms')} ms",
        f"robot call round trip      {report['robot_call_round_trip_ms']:.4f} ms "
        f"(in-process {report['robot_call_direct_ms']:.4f} ms, overhead {report['robot_call_overhead_ms']:.4f} ms, "
        f"target <= {TARGET_CALL_OVERHEAD_MS:g})",
        f"wall limit -> restored     {s('wall_limit_to_restored_ms')} ms   (target < {TARGET_KILL_TO_RESTORED_MS:g})",
        f"stop() -> restored         {s('stop_to_restored_ms')} ms",
        f"meets targets: {'yes' if report['meets_targets'] else 'NO'}",
    ]
    return "\n".join(lines)


def cmd_bench_sandbox(args: argparse.Namespace, settings: Settings) -> int:
    repeats = int(getattr(args, "repeats", 5) or 5)
    calls = int(getattr(args, "calls", 2000) or 2000)
    report = run_bench(settings.sandbox, repeats=repeats, calls=calls, scene=settings.sim.scene)
    if getattr(args, "json", False):
        print(json.dumps(report))
    else:
        print(format_report(report))
    return 0
