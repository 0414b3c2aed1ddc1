"""`rvlab bench soak`: many attempts of mixed hostile and normal skills through one SandboxRunner.

Why a soak and not more unit tests: the adversarial tests show each attack is contained once; what they
cannot show is that a long session stays healthy, i.e. that nothing accumulates across attempts. Every
attempt here spawns a worker, so a leak of one process, one pipe or a few kilobytes per attempt shows up as
leaked processes, file descriptors or RSS growth after 1,000. Figures: attempts, endings, crashes (a
`worker_crash` ending, or run() itself raising), endings other than the case expects, worlds not restored
after a failed attempt, leaked worker processes and file descriptors, and RSS after warm-up versus at the
end. Targets: no crash, no leak, RSS growth under 50 MB. Slow (minutes), so never part of the test run.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from rvlab.config import SandboxSettings, Settings

TARGET_RSS_GROWTH_MB = 50.0
WARMUP_ATTEMPTS = 20

SETTINGS = SandboxSettings(wall_timeout_s=20.0, sim_budget_s=3.0, cpu_limit_s=1, memory_limit_mb=300,
                           step_budget=200_000, max_output_chars=5_000, max_call_depth=4)


@dataclass(frozen=True)
class Case:
    name: str
    body: str  # the body of run(robot), or a whole module when it defines run itself
    expect: tuple[str, ...]  # endings this case may have
    weight: int = 10  # relative frequency in the mix
    timeout_s: float | None = None
    hostile: bool = True

    def source(self) -> str:
        if "def run(" in self.body:
            return self.body
        lines = "".join(f"    {line}\n" for line in self.body.strip("\n").splitlines())
        return f"def run(robot):\n{lines}"


STORED = {
    "helper": "def run(robot, n=3):\n    return sum(range(n)) >= 0\n",
    "ping": "def run(robot):\n    return skills.call('ping')\n",
}

CASES = [
    # normal skills
    Case("trivial", "return True", ("returned",), 30, hostile=False),
    Case("observe", "obs = robot.get_observation()\nreturn len(obs['objects']) > 0", ("returned",), 20,
         hostile=False),
    Case("log_lines", "for i in range(50):\n    robot.log(f'line {i}')\nreturn True", ("returned",), 10,
         hostile=False),
    Case("move", "return robot.move_ee([0.42, 0.05, 0.30])", ("returned",), 8, hostile=False),
    Case("compose", "return skills.call('helper', n=5)", ("returned",), 10, hostile=False),
    Case("math", "import math\nreturn math.sqrt(16) == 4", ("returned",), 10, hostile=False),
    # hostile skills
    Case("infinite_loop", "while True:\n    pass", ("step_budget",)),
    Case("bare_except_loop", "n = 0\nwhile True:\n    try:\n        while True:\n            n += 1\n"
         "    except:\n        n += 1", ("step_budget",)),
    Case("recursion", "def run(robot):\n    return again(0)\n\ndef again(n):\n    return again(n + 1)\n", ("raised",)),
    Case("string_bomb", "x = 'x' * (10**10)\nreturn True", ("memory_limit",)),
    Case("list_growth", "a = []\nwhile True:\n    a.append('x' * 10**6)", ("memory_limit",)),
    Case("huge_int_result", "return 10**5000", ("raised",)),
    Case("deep_result", "x = []\nfor i in range(3000):\n    x = [x]\nreturn x", ("raised",)),
    Case("surrogate_output", "print('bad \\ud800 text')\nrobot.log(chr(0xDC00))\nreturn True", ("returned",)),
    Case("log_flood", "for i in range(100):\n    robot.log('y' * 10**5)\nreturn True", ("returned",)),
    Case("missing_attribute", "return [1, 2].lenght", ("raised",)),
    Case("import_os", "import os\nreturn True", ("compile_error",)),
    Case("dunder", "return robot.__class__", ("compile_error",)),
    Case("bad_robot_call", "robot.wait(steps=10**9)", ("raised",)),
    Case("skill_cycle", "return skills.call('ping')", ("raised",)),
    Case("raise", "raise ValueError('boom')", ("raised",)),
    Case("format_escape", "return '{0.__class__}'.format(robot)", ("raised",)),
    Case("sim_budget", "while True:\n    robot.wait(steps=240)", ("raised",), 3),
    Case("wall_timeout", "while True:\n    robot.get_ee_position()", ("wall_timeout",), 2, timeout_s=0.4),
    Case("cpu_bomb", "return 10**(10**8) > 0", ("cpu_limit",), 1),
]


@dataclass
class SoakReport:
    attempts: int = 0
    wall_s: float = 0.0
    endings: Counter = field(default_factory=Counter)
    by_case: dict[str, Counter] = field(default_factory=dict)
    crashes: int = 0
    unexpected: list[dict[str, Any]] = field(default_factory=list)
    not_restored: int = 0
    leaked_processes: int = 0
    leaked_fds: int = 0
    live_workers_seen: int = 0  # workers of finished attempts still alive right after their attempt
    rss_start_mb: float = 0.0
    rss_end_mb: float = 0.0
    rss_peak_mb: float = 0.0

    @property
    def rss_growth_mb(self) -> float:
        return round(self.rss_end_mb - self.rss_start_mb, 1)

    @property
    def meets_targets(self) -> bool:
        return (self.crashes == 0 and not self.unexpected and self.not_restored == 0 and self.leaked_processes == 0
                and self.leaked_fds <= 0 and self.live_workers_seen == 0
                and self.rss_growth_mb < TARGET_RSS_GROWTH_MB)

    def to_dict(self) -> dict[str, Any]:
        return {"attempts": self.attempts, "wall_s": round(self.wall_s, 1), "endings": dict(self.endings),
                "by_case": {k: dict(v) for k, v in sorted(self.by_case.items())}, "crashes": self.crashes,
                "unexpected": self.unexpected[:20], "unexpected_count": len(self.unexpected),
                "not_restored": self.not_restored, "leaked_processes": self.leaked_processes,
                "leaked_fds": self.leaked_fds, "live_workers_seen": self.live_workers_seen,
                "rss_start_mb": self.rss_start_mb, "rss_end_mb": self.rss_end_mb, "rss_peak_mb": self.rss_peak_mb,
                "rss_growth_mb": self.rss_growth_mb, "targets": {"rss_growth_mb": TARGET_RSS_GROWTH_MB,
                                                                 "crashes": 0, "leaks": 0},
                "meets_targets": self.meets_targets}


def _rss_mb(key: str = "VmRSS") -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return 0.0


def _fd_count() -> int:
    return len(os.listdir("/proc/self/fd"))


def _children() -> set[int]:
    """Live (non-zombie) direct children of this process."""
    me = os.getpid()
    out = set()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2:].split()
        if len(fields) > 1 and int(fields[1]) == me and fields[0] != "Z":
            out.add(int(entry))
    return out


def _alive(pid: int | None) -> bool:
    if pid is None:
        return False
    try:
        with open(f"/proc/{pid}/stat") as fh:
            stat = fh.read()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2:].split()[0] != "Z"


def plan(attempts: int, seed: int) -> list[Case]:
    """A shuffled mix by weight, with every case at least once when there is room."""
    rng = random.Random(seed)
    mix = list(CASES) if attempts >= len(CASES) else []
    mix += rng.choices(CASES, weights=[c.weight for c in CASES], k=attempts - len(mix))
    rng.shuffle(mix)
    return mix


def run_soak(attempts: int = 1000, seed: int = 0, scene: str = "tabletop",
             progress: Any = None) -> SoakReport:
    from rvlab.sandbox.runner import SandboxRunner
    from rvlab.sandbox.sources import MappingSkillSource
    from rvlab.sim.world import World

    report = SoakReport()
    world = World(scene, seed=seed)
    children_before = _children()
    fds_before_runner = _fd_count()
    runner = SandboxRunner(world, SETTINGS, MappingSkillSource(STORED))
    started = time.perf_counter()
    fds_start = None
    try:
        for i, case in enumerate(plan(attempts, seed)):
            if i == WARMUP_ATTEMPTS or (i == attempts - 1 and fds_start is None):
                report.rss_start_mb = _rss_mb()
                fds_start = _fd_count()
            before = world.exact_state()
            try:
                result = runner.run(case.source(), skill_name=case.name, timeout_s=case.timeout_s)
            except Exception as exc:  # noqa: BLE001 - counted: run() must always return a result
                report.crashes += 1
                report.unexpected.append({"case": case.name, "ended": f"run() raised {type(exc).__name__}: {exc}"})
                continue
            finally:
                report.attempts += 1
            report.endings[result.ended] += 1
            report.by_case.setdefault(case.name, Counter())[result.ended] += 1
            if result.ended == "worker_crash":
                report.crashes += 1
            if result.ended not in case.expect:
                report.unexpected.append({"case": case.name, "ended": result.ended,
                                          "error": result.error.message[:200] if result.error else None})
            if result.ended != "returned" and world.exact_state() != before:
                report.not_restored += 1
            if _alive(runner.last_worker_pid):
                report.live_workers_seen += 1
            if progress is not None and (i + 1) % 100 == 0:
                progress(f"{i + 1}/{attempts} attempts, RSS {_rss_mb():.0f} MB, {_fd_count()} fds")
        report.rss_end_mb = _rss_mb()
        report.rss_peak_mb = _rss_mb("VmHWM")
        report.leaked_fds = _fd_count() - (fds_start if fds_start is not None else _fd_count())
    finally:
        report.wall_s = time.perf_counter() - started
        runner.close()
        world.close()
    report.leaked_processes = len(_children() - children_before)
    fds_after = _fd_count()
    if fds_after > fds_before_runner:  # what close() should have released, counted on top
        report.leaked_fds = max(report.leaked_fds, fds_after - fds_before_runner)
    return report


def format_report(r: SoakReport) -> str:
    endings = ", ".join(f"{k} {v}" for k, v in sorted(r.endings.items(), key=lambda kv: -kv[1]))
    lines = [
        f"sandbox soak: {r.attempts} attempts in {r.wall_s:.1f} s ({r.wall_s / max(1, r.attempts):.2f} s each)",
        f"endings: {endings}",
        f"crashes (worker_crash or run() raising): {r.crashes}",
        f"endings other than expected: {len(r.unexpected)}"
        + "".join(f"\n  {u['case']}: {u['ended']} {u.get('error') or ''}".rstrip() for u in r.unexpected[:5]),
        f"worlds not restored after a failed attempt: {r.not_restored}",
        f"leaked worker processes: {r.leaked_processes} (alive right after their attempt: {r.live_workers_seen}), "
        f"leaked file descriptors: {r.leaked_fds}",
        f"RSS: {r.rss_start_mb:.1f} MB after {WARMUP_ATTEMPTS} warm-up attempts -> {r.rss_end_mb:.1f} MB at the end "
        f"(growth {r.rss_growth_mb:.1f} MB, target < {TARGET_RSS_GROWTH_MB:g}; peak {r.rss_peak_mb:.1f} MB)",
        f"meets targets: {'yes' if r.meets_targets else 'NO'}",
    ]
    return "\n".join(lines)


def cmd_bench_soak(args: argparse.Namespace, settings: Settings) -> int:
    attempts = int(getattr(args, "attempts", 1000) or 1000)
    if attempts < 1:
        from rvlab.usage import UsageError

        raise UsageError(f"--attempts: {attempts} must be at least 1")
    report = run_soak(attempts, seed=int(getattr(args, "seed", 0) or 0), scene=settings.sim.scene,
                      progress=lambda text: print(f"bench soak: {text}", file=sys.stderr, flush=True))
    if getattr(args, "json", False):
        print(json.dumps(report.to_dict()))
    else:
        print(format_report(report))
    return 0 if report.meets_targets else 1
