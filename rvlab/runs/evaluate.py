"""`rvlab eval`: N independent learning sessions, J at a time, each in a process and a home of its own.

Independent means: each run starts from the same library (the seed skills only, or with `--library DIR` a
copy of DIR's skill files in `<eval>/run-<i>/library`), has its own scene seed (base seed + i - 1) and its
own run directory, so no run can learn from another and DIR is never written. With `--no-store` no run
stores what it verifies either, so every task of a run meets the starting library as it is (eval.json
records `store: false`; older ones, without the field, stored). With `--suite` every run
runs the suite's tasks (`--task-file`) instead of the curriculum (a suite whose tasks carry hidden judges
gives its runs no seed: a judge is written for the layout its task file names, the task's seed or else the
scene's fixed layout, so every run starts each task there; rvlab.runs.meant), so runs and evaluations compare
task by task: a held-out suite against the seed skills and against a learned library is the point. Separate
processes because the simulator, the sandbox worker and the embedded index are per process, and a crash
in one run must not take the others down. Each child is `python -m rvlab --auto --json --home ...`: the
same path a person would run, nothing special for evaluation. The engine decides only where those children
run: `local` (default) as `--jobs` processes here, `ray` as one Ray task per run on a Ray cluster
(ray_engine.py); both call `execute_run`, so the evaluation directory is the same either way.

Layout of an evaluation directory:
    <eval>/eval.json                  the plan (suite, starting library, whether runs store skills, child
                                      commands) and each run's exit status, seed, duration and run directory
    <eval>/run-<i>/                   the run's home: library/, runs/<id>/ (a normal run directory)
    <eval>/run-<i>/stdout.json        the run's JSON summary
    <eval>/run-<i>/stderr.log         its progress
    <eval>/report.md, report.json, plots/*.png
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, TextIO

from rvlab.library import dirlayout
from rvlab.library.skillfile import valid_name
from rvlab.runs.rundir import EVAL_FILE, SEED_LIBRARY
from rvlab.textsafe import terminal_text

SHARED_COLLECTION_ENV = "RVLAB_LIBRARY__QDRANT_COLLECTION"
# Child progress lines worth echoing: one per proposal, verdict and stored skill.
_ECHO = re.compile(r"^\[task \d+\] (proposed |attempt \d+: (SUCCESS|failure)|stored skill )")


class NotALibrary(ValueError):
    """`--library DIR` names something that is not a skill library."""


def check_library(path: Path) -> Path:
    """DIR as an absolute path if it is a skill library (a `skills/` folder); raises NotALibrary saying why not.

    Checked by hand rather than by opening a SkillLibrary, which would turn an empty directory into a new
    library, i.e. write to DIR."""
    path = path.expanduser()
    if not path.is_dir():
        raise NotALibrary(f"{path}: no such directory")
    if not (path / dirlayout.SKILLS_DIR).is_dir():
        raise NotALibrary(f"{path} is not a skill library (no {dirlayout.SKILLS_DIR}/ folder)")
    return path.resolve()


def copy_library(source: Path, dest: Path) -> int:
    """Copy the skill files (code and sidecars) of `source` into a new library at `dest`; returns the count.

    Only the files that are the library's truth: not its index (an embedded Qdrant directory another
    process may hold open, and derived anyway), nor `library.json`, whose id names the Qdrant server
    collection (a copied id would make a run with --qdrant-url write into DIR's collection). The child
    opens `dest` as an existing library, writes a new manifest, and builds the index from the files on its
    first search, the same path as after `rvlab skills reindex`, so search agrees with the files."""
    copied = 0
    for skill in sorted(p for p in (source / dirlayout.SKILLS_DIR).iterdir() if p.is_dir() and valid_name(p.name)):
        for file in sorted(f for f in skill.iterdir() if f.is_file() and dirlayout.VERSION_FILE_RE.match(f.name)):
            target = dest / dirlayout.SKILLS_DIR / skill.name / file.name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(file, target)
            copied += 1
    (dest / dirlayout.SKILLS_DIR).mkdir(parents=True, exist_ok=True)
    return copied


@dataclass
class EvalPlan:
    out_dir: Path
    runs: int
    jobs: int = 1
    base_seed: int = 0
    child_args: list[str] = field(default_factory=list)  # forwarded flags (--llm, --tasks, ...)
    record: str | None = None  # --record FILE: each run records to FILE with its run number added
    suite_name: str | None = None  # --suite: the suite's name ...
    task_file: Path | None = None  # ... and its file, which every run runs instead of the curriculum
    library: Path | None = None  # --library DIR: each run's library starts as a copy of DIR (None: seed skills)
    engine: str = "local"  # local: `jobs` processes on this machine; ray: one Ray task per run (ray_engine.py)
    ray_address: str = ""  # --address: an existing Ray cluster ("" starts a local Ray instance)
    ray_retries: int = 2  # a run whose Ray worker dies is started again this many times
    store: bool = True  # False (--no-store): each run verifies skills but stores none, so its library stays
    # the starting one and every task meets that library as it is (a true seed-skills-only ablation)
    fixed_layout: bool = False  # no seed of the runs' own: tasks start on the layouts their file names (judged
    # suites, `judged_suite`)

    @property
    def library_choice(self) -> str:
        """As eval.json records it: "seed", or DIR's absolute path."""
        return str(self.library) if self.library else SEED_LIBRARY

    def home(self, index: int) -> Path:
        return self.out_dir / f"run-{index}"

    def seed(self, index: int) -> int | None:
        return None if self.fixed_layout else self.base_seed + index - 1

    def command(self, index: int) -> list[str]:
        home = self.home(index)
        seed = self.seed(index)
        cmd = [sys.executable, "-m", "rvlab", "--auto", "--json", "--home", str(home), "--library",
               str(home / "library"), *(["--seed", str(seed)] if seed is not None else []), *self.child_args]
        if self.task_file:
            cmd += ["--task-file", str(self.task_file)]
        if self.record:
            path = Path(self.record)
            cmd += ["--record", str(path.with_name(f"{path.stem}.run-{index}{path.suffix}"))]
        return cmd


def judged_suite(task_file: Path | None) -> bool:
    """Whether a suite's tasks carry hidden judges (then its runs keep the layouts its file names)."""
    from rvlab.runs.meant import suite_judges

    return bool(task_file and suite_judges(task_file))


@dataclass
class RunOutcome:
    index: int
    seed: int | None
    home: str
    exit_code: int | None = None
    duration_s: float = 0.0
    run_dirs: list[str] = field(default_factory=list)
    summary: dict[str, Any] | None = None


class Progress:
    """Lines on stderr from several threads, never interleaved mid-line; with `status` (a
    `rvlab.progress.StatusLine`), through it, so its count and estimate stay under them on a terminal."""

    def __init__(self, out: TextIO, status: Any = None) -> None:
        self.out, self._lock, self.status = out, threading.Lock(), status

    def __call__(self, text: str) -> None:
        if self.status is not None:
            self.status.line(text)  # escaped there: a child's lines quote skills and models
            return
        with self._lock:
            print(terminal_text(text), file=self.out, flush=True)  # a child's lines quote skills and models


def finished_line(plan: EvalPlan, outcome: RunOutcome) -> str:
    """The progress line for a finished run, the same for every engine."""
    home = Path(outcome.home)
    tasks = (outcome.summary or {}).get("tasks") or []
    done = f"{sum(bool(t.get('success')) for t in tasks)}/{len(tasks)} tasks succeeded" if outcome.summary else \
        f"no summary (see {home / 'stderr.log'})"
    return (f"eval: run {outcome.index}/{plan.runs} finished (exit {outcome.exit_code}, "
            f"{outcome.duration_s:.0f} s): {done}")


def execute_run(plan: EvalPlan, index: int, say: Callable[[str], None],
                on_start: Callable[[subprocess.Popen], None] | None = None,
                preexec: Callable[[], None] | None = None, env: dict[str, str] | None = None) -> RunOutcome:
    """One run from an empty home to its outcome: copy the starting library, run the child, read its summary.

    Every engine runs exactly this (the local one in a thread, Ray in a task), so the evaluation directory
    cannot depend on the engine. `on_start` gets the child process (to stop it on Ctrl-C); `preexec` runs in
    the child before exec; `env` replaces the inherited environment."""
    from rvlab.runs.rundir import runs_under_home

    home = plan.home(index)
    outcome = RunOutcome(index, plan.seed(index), str(home))
    home.mkdir(parents=True, exist_ok=True)
    if plan.library:
        try:
            copied = copy_library(plan.library, home / "library")
        except OSError as exc:  # this run fails (no exit code); the others go on
            say(f"eval: run {index}/{plan.runs} not started: cannot copy the library {plan.library}: {exc}")
            return outcome
        say(f"eval: run {index}/{plan.runs}: library starts as a copy of {plan.library} ({copied} skill files)")
    layout = f"seed {outcome.seed if outcome.seed is not None else 'none: the layouts the suite names'}"
    say(f"eval: run {index}/{plan.runs} started ({layout}, home {home})")
    started = time.perf_counter()
    env = dict(env if env is not None else os.environ)
    # With --qdrant-url each run keeps a collection of its own library's: a shared collection named in the
    # settings would let the runs learn from one another
    env[SHARED_COLLECTION_ENV] = ""
    with open(home / "stdout.json", "w", encoding="utf-8") as out, \
            open(home / "stderr.log", "w", encoding="utf-8") as log:
        proc = subprocess.Popen(plan.command(index), stdout=out, stderr=subprocess.PIPE, text=True,
                                stdin=subprocess.DEVNULL, env=env,
                                preexec_fn=preexec)
        if on_start:
            on_start(proc)
        assert proc.stderr is not None
        for line in proc.stderr:
            log.write(line)
            log.flush()
            if _ECHO.match(line):
                say(f"[run {index}] {line.rstrip()}")
        outcome.exit_code = proc.wait()
    outcome.duration_s = round(time.perf_counter() - started, 3)
    outcome.run_dirs = [str(p) for p in runs_under_home(home)]
    try:
        outcome.summary = json.loads((home / "stdout.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        outcome.summary = None
    return outcome


def _run_one(plan: EvalPlan, index: int, say: Progress, procs: dict[int, subprocess.Popen],
             stopping: threading.Event) -> RunOutcome:
    if stopping.is_set():
        return RunOutcome(index, plan.seed(index), str(plan.home(index)))
    if say.status is not None:
        say.status.start_one()
    outcome = execute_run(plan, index, say, on_start=lambda proc: procs.__setitem__(index, proc))
    procs.pop(index, None)
    say(finished_line(plan, outcome))
    if say.status is not None:
        say.status.finish_one(outcome.duration_s)
    return outcome


def run_eval(plan: EvalPlan, err: TextIO | None = None) -> list[RunOutcome]:
    """Run the plan's runs here, `plan.jobs` at a time; Ctrl-C stops the children and raises KeyboardInterrupt.
    The ray engine is `rvlab.runs.ray_engine.run_eval_ray` (which builds on this module; `cmd_eval` picks)."""
    from rvlab.progress import StatusLine

    plan.out_dir.mkdir(parents=True, exist_ok=True)
    out = err or sys.stderr
    say = Progress(out, StatusLine(out, "eval", total=plan.runs, unit="run", parallel=plan.jobs))
    procs: dict[int, subprocess.Popen] = {}
    stopping = threading.Event()
    write_plan(plan, [])
    pool = ThreadPoolExecutor(max_workers=max(1, plan.jobs))
    try:
        futures = [pool.submit(_run_one, plan, i, say, procs, stopping) for i in range(1, plan.runs + 1)]
        outcomes = [f.result() for f in futures]
    except KeyboardInterrupt:
        stopping.set()
        for proc in list(procs.values()):
            proc.terminate()
        raise
    finally:
        pool.shutdown(wait=True)
        say.status.close()
    write_plan(plan, outcomes)
    return outcomes


def write_plan(plan: EvalPlan, outcomes: list[RunOutcome]) -> None:
    suite = {"name": plan.suite_name or plan.task_file.stem, "path": str(plan.task_file)} if plan.task_file else None
    data = {"runs": plan.runs, "jobs": plan.jobs, "engine": plan.engine, "base_seed": plan.base_seed,
            "child_args": plan.child_args,
            "suite": suite, "library": plan.library_choice, "store": plan.store, "fixed_layout": plan.fixed_layout,
            "commands": [plan.command(i) for i in range(1, plan.runs + 1)],
            "outcomes": [{k: v for k, v in asdict(o).items() if k != "summary"} for o in outcomes]}
    (plan.out_dir / EVAL_FILE).write_text(json.dumps(data, indent=2), encoding="utf-8")
