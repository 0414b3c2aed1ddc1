"""`rvlab bench solve [TEXT]`: how long `rvlab solve TEXT --no-store` takes from process start, phase by phase.

Why a benchmark and not a timed test: the figure is wall time on whatever machine runs it, and a shared machine
makes any bound flaky. It runs the real command as a person does (a fresh process each time, imports included)
on a copy of the library, so the library itself is never changed, and reads the phases from the run's own
record: every event carries its wall time (`events.jsonl`), so the phases are data, not parsed progress text.

Phases of one run, from just before the process is spawned (t = 0):
- start: the run begins (`run_started`): imports, preflight, the library, the world and the sandbox worker;
- first attempt: its code starts running (`execution_started`): the proposal, the sub-goals, retrieval and
  planning (none for direct reuse);
- attempt: the first attempt's run and verdict (`execution_started` to its `verdict_ready`);
- total: until the process has exited.
CPU is the process's user + system seconds with its children (the sandbox worker), from `wait4`: on a loaded
machine that, not wall time, is the figure to compare. With `--imports` the process runs under
`python -X importtime` and the heavy modules it imported are named (each with the moment it was first seen).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

DEFAULT_TEXT = "put cube_red in the box"
WATCHED = ("torch", "sentence_transformers", "qdrant_client", "textual", "rich")
"""Modules worth naming when a solve imports them: the embedding model's, the index's and the lab's (which the
core never imports). Not pybullet: rvlab.sim imports it with stderr closed (its banner), so its line is lost."""


@dataclass
class SolveRun:
    """One `rvlab solve` process: its phases in seconds from spawn (None where the run had no such event)."""

    exit_code: int
    start_s: float | None
    first_attempt_s: float | None
    attempt_s: float | None
    total_s: float
    cpu_s: float
    reused: str = ""
    success: bool = False
    llm_calls: int = 0
    imported: dict[str, float] = field(default_factory=dict)  # watched module -> seconds from spawn


def _events(run_dir: Path) -> list[dict[str, Any]]:
    path = run_dir / "events.jsonl"
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def phases(events: list[dict[str, Any]], t0: float) -> tuple[float | None, float | None, float | None]:
    """(start, first attempt, attempt) in seconds from `t0`, read from a run's events."""
    def first(kind: str, attempt: int | None = None) -> dict[str, Any] | None:
        return next((e for e in events if e.get("kind") == kind and (attempt is None or e.get("attempt") == attempt)),
                    None)

    started = first("run_started")
    running = first("execution_started")
    verdict = first("verdict_ready", running["attempt"]) if running is not None else None
    return (None if started is None else started["t"] - t0, None if running is None else running["t"] - t0,
            None if running is None or verdict is None else verdict["t"] - running["t"])


def _read_stamped(stream: Any, lines: list[tuple[float, str]]) -> None:
    for line in iter(stream.readline, ""):
        lines.append((time.time(), line))


def imported_modules(lines: list[tuple[float, str]], t0: float) -> dict[str, float]:
    """The watched modules `-X importtime` reported, each with when its line came (seconds from `t0`): a module's
    line is written when its import finishes."""
    seen: dict[str, float] = {}
    for stamp, line in lines:
        if not line.startswith("import time:"):
            continue
        name = line.rsplit("|", 1)[-1].strip()
        if name in WATCHED and name not in seen:
            seen[name] = round(stamp - t0, 3)
    return seen


def run_solve(text: str, home: Path, library: Path, llm: str, scene: str | None = None,
              imports: bool = False) -> SolveRun:
    """One `rvlab solve TEXT --no-store --json` in a fresh process, timed from just before it is spawned."""
    cmd = [sys.executable] + (["-X", "importtime"] if imports else []) + [
        "-m", "rvlab", "solve", text, "--no-store", "--json", "--home", str(home), "--library", str(library),
        "--llm", llm] + (["--scene", scene] if scene else [])
    t0 = time.time()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            errors="backslashreplace")
    lines: list[tuple[float, str]] = []
    reader = threading.Thread(target=_read_stamped, args=(proc.stderr, lines), daemon=True)
    reader.start()
    out = proc.stdout.read() if proc.stdout is not None else ""
    _, status, usage = os.wait4(proc.pid, 0)
    total = time.time() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    reader.join(10)
    try:
        summary = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
    except json.JSONDecodeError:
        summary = {}
    task = (summary.get("tasks") or [{}])[0]
    start, first_attempt, attempt = phases(_events(Path(summary.get("run_dir", ""))), t0) if summary else (
        None, None, None)
    return SolveRun(proc.returncode, start, first_attempt, attempt, total, usage.ru_utime + usage.ru_stime,
                    reused=str(task.get("reused") or ""), success=bool(task.get("success")),
                    llm_calls=int(task.get("llm_calls") or 0), imported=imported_modules(lines, t0))


def prepare_library(tmp: Path, source: Path | None) -> Path:
    """A copy of `source` (its index left behind: rebuilt from the files if a run needs it), or a new library
    of the repository's seed skills when `source` is None."""
    target = tmp / "library"
    if source is None:
        from rvlab.library.store import SkillLibrary, default_seed_dir

        SkillLibrary(target, seed_dir=default_seed_dir())  # created and seeded (files only)
        return target
    if not (source / "skills").is_dir():
        raise ValueError(f"--library {source}: no skill library there (no skills/ directory)")
    shutil.copytree(source, target, ignore=lambda d, names: ["index"] if Path(d) == source else [])
    return target


def _median(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return round(statistics.median(known), 3) if known else None


def run_bench(text: str, source: Path | None, runs: int, llm: str, scene: str | None = None, imports: bool = False,
              progress: Any = None) -> dict[str, Any]:
    """`runs` timed solves after one untimed warm-up (it builds the copy's index if the run searches, and warms
    the file cache, as a person's second solve finds it)."""
    say = progress or (lambda msg: None)
    with tempfile.TemporaryDirectory(prefix="rvlab-bench-solve-") as name:
        tmp = Path(name)
        library = prepare_library(tmp, source)
        say("warm-up run (not timed)")
        run_solve(text, tmp / "home", library, llm, scene)
        timed = []
        for i in range(runs):
            say(f"run {i + 1} of {runs}")
            timed.append(run_solve(text, tmp / "home", library, llm, scene, imports))
    return {"text": text, "library": str(source) if source is not None else "seed skills", "llm": llm,
            "runs": [asdict(r) for r in timed],
            "median": {k: _median([getattr(r, k) for r in timed])
                       for k in ("start_s", "first_attempt_s", "attempt_s", "total_s", "cpu_s")}}


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def cmd_bench_solve(args: argparse.Namespace, settings: Any) -> int:
    from rvlab.textsafe import terminal_text
    from rvlab.usage import UsageError

    if args.runs < 1:
        raise UsageError(f"--runs: {args.runs} is not a number of runs; give 1 or more")
    text = " ".join(str(args.text).split())
    if not text:
        raise UsageError(f"TEXT: the task is empty; say what to do, e.g. \"{DEFAULT_TEXT}\"")
    source = None if args.seeds else Path(settings.library_dir)
    try:
        result = run_bench(text, source, args.runs, args.llm, getattr(args, "scene", None), args.imports,
                           progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(terminal_text(f"rvlab solve {text!r} --no-store, library {result['library']}, --llm {result['llm']}"))
    print("run  exit  start s  first attempt s  attempt s  total s  CPU s  reused")
    for i, r in enumerate(result["runs"], 1):
        print(f"{i:>3}  {r['exit_code']:>4}  {_fmt(r['start_s']):>7}  {_fmt(r['first_attempt_s']):>15}  "
              f"{_fmt(r['attempt_s']):>9}  {_fmt(r['total_s']):>7}  {_fmt(r['cpu_s']):>5}  "
              + terminal_text(r["reused"] or ("-" if r["success"] else "failed")))
        if args.imports:
            named = ", ".join(f"{m} at {s:.2f} s" for m, s in r["imported"].items()) or "none of " + ", ".join(WATCHED)
            print(f"     imported: {named}")
    m = result["median"]
    print(f"median: start {_fmt(m['start_s'])} s, first attempt at {_fmt(m['first_attempt_s'])} s, attempt "
          f"{_fmt(m['attempt_s'])} s, total {_fmt(m['total_s'])} s wall, {_fmt(m['cpu_s'])} s CPU")
    return 0
