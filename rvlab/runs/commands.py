"""`rvlab report` and `rvlab eval`: argument handling only; the work is in report.py and evaluate.py.

Output contract (as `--auto`): progress and messages on stderr; stdout carries the result: the aggregate
table and the report's path, or with `--json` exactly one JSON document.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from rvlab.config import Settings
from rvlab.textsafe import terminal_text


def _usage(message: str) -> Exception:
    from rvlab.usage import UsageError

    return UsageError(message)


def _load_sets(run_dirs: list[str], compare: list[str] | None) -> list[Any]:
    from rvlab.runs.metrics import RunSet
    from rvlab.runs.rundir import RunDirError, expand_run_dirs, shared_eval_info

    given = [run_dirs] + ([compare] if compare else [])
    try:
        groups = [expand_run_dirs(paths) for paths in given]
    except RunDirError as exc:
        raise _usage(str(exc)) from None
    sets = [RunSet.load(paths, sources=raw, origin=shared_eval_info(raw)) for paths, raw in zip(groups, given)]
    if len(sets) == 2:
        alike = sets[0].label == sets[1].label  # same model: what differs is where they started (or their dirs)
        for i, s in enumerate(sets):
            s.label = f"{chr(65 + i)}: {s.label}" + (f" ({s.short_label})" if alike else "")
    return sets


def _print_result(files: Any, sets: list[Any], as_json: bool, out: TextIO, extra: dict[str, Any] | None = None) -> None:
    from rvlab.runs.report import aggregate_table, per_task_text

    if as_json:
        print(json.dumps(files.data | (extra or {}), default=str), file=out)
        return
    # task names, failures and model names come from the runs: control characters are shown as escapes
    print(terminal_text(aggregate_table(sets)), file=out)
    tasks = per_task_text(sets)
    if tasks:
        print(terminal_text(f"\n{tasks}"), file=out)
    print(terminal_text(f"\nreport: {files.markdown}"), file=out)


def default_report_dir(run_dirs: list[Path], settings: Settings) -> Path:
    """One run: `<run>/report`. Several: `<home>/reports/<time>` (no run directory is more theirs)."""
    if len(run_dirs) == 1:
        return run_dirs[0] / "report"
    return settings.home_dir / "reports" / time.strftime("%Y%m%d-%H%M%S")


def cmd_report(args: argparse.Namespace, settings: Settings, out: TextIO | None = None,
               err: TextIO | None = None) -> int:
    from rvlab.runs.report import write_report
    from rvlab.runs.rundir import expand_run_dirs

    out, err = out or sys.stdout, err or sys.stderr

    sets = _load_sets(args.run_dirs, args.compare)
    out_dir = Path(args.out).expanduser() if args.out else \
        default_report_dir(expand_run_dirs(args.run_dirs) + (expand_run_dirs(args.compare) if args.compare else []),
                           settings)
    files = write_report(sets, out_dir)
    print(f"wrote {files.markdown} and {len(files.plots)} plot(s)", file=err)
    _print_result(files, sets, args.json, out)
    return 0


def _forwarded(args: argparse.Namespace, store: bool = True) -> list[str]:
    """The flags each child run gets as given (unset ones are left to the child's own settings layers), and
    `--no-store` when the evaluation stores nothing (`store` is the effective loop.store: the flag, the
    environment or the config file), so every child command says so itself, on any engine's machine."""
    flags = [("--llm", "llm"), ("--model", "model"), ("--replay", "replay"), ("--scene", "scene"),
             ("--retries", "retries"), ("--tasks", "tasks"), ("--qdrant-url", "qdrant_url")]
    out: list[str] = []
    for flag, name in flags:
        value = getattr(args, name, None)
        if value is not None:
            out += [flag, str(value)]
    if not store:
        out.append("--no-store")
    return out


def _suite(value: str | None, scene: str) -> tuple[str | None, Path | None]:
    """`--suite NAME|FILE` -> (the suite's name, its file), read once here so a bad file fails before any run
    (`scene`: where its tasks without a scene run)."""
    if not value:
        return None, None
    from rvlab.tasks.given import load_runnable
    from rvlab.tasks.suites import check_judges, resolve_suite
    from rvlab.tasks.taskfile import TaskFileError

    try:
        path = resolve_suite(value)
        task_file = load_runnable(path, scene)
        check_judges(task_file, scene)  # a hidden judge that fits no scene: said before any run
        return task_file.name, path
    except TaskFileError as exc:
        raise _usage(f"--suite: {exc}") from None


def _starting_library(value: str | None) -> Path | None:
    """`--library seed|DIR` -> None (seed skills only) or DIR, checked to be a library."""
    from rvlab.runs.evaluate import NotALibrary, check_library
    from rvlab.runs.rundir import SEED_LIBRARY

    if not value or value == SEED_LIBRARY:
        return None
    try:
        return check_library(Path(value))
    except NotALibrary as exc:
        raise _usage(f"--library: {exc}; give a skill library directory, or 'seed' for the seed skills only") \
            from None


def cmd_eval(args: argparse.Namespace, settings: Settings, out: TextIO | None = None,
             err: TextIO | None = None) -> int:
    from rvlab.runs.evaluate import EvalPlan, judged_suite, run_eval
    from rvlab.runs.metrics import RunSet
    from rvlab.runs.report import write_report
    from rvlab.runs.rundir import EVAL_FILE, read_eval_info

    out, err = out or sys.stdout, err or sys.stderr

    if args.runs < 1:
        raise _usage("--runs must be at least 1")
    if args.jobs < 1:
        raise _usage("--jobs must be at least 1")
    engine = getattr(args, "engine", None) or settings.eval.engine
    address = getattr(args, "address", None) or settings.eval.ray_address
    if address and engine != "ray":
        raise _usage("--address names a Ray cluster: it needs --engine ray")
    if engine == "ray":
        from rvlab.runs.ray_engine import EngineUnavailable, address_problem, import_ray

        problem = address_problem(address, "--address" if getattr(args, "address", None) else "eval.ray_address")
        if problem:
            raise _usage(problem)
        try:
            import_ray()
        except EngineUnavailable as exc:
            raise _usage(str(exc)) from None
    from rvlab.preflight import PreflightError, check_run

    try:  # every run would fail the same way: say it once, before any starts
        check_run(settings)
    except PreflightError as exc:
        raise _usage(str(exc)) from None
    suite_name, task_file = _suite(getattr(args, "suite", None), settings.sim.scene)
    library = _starting_library(getattr(args, "library", None))
    out_dir = Path(args.out).expanduser() if args.out else \
        settings.home_dir / "evals" / time.strftime("%Y%m%d-%H%M%S")
    if (out_dir / EVAL_FILE).exists() or (out_dir / "run-1").exists():
        raise _usage(f"{out_dir} already holds an evaluation; choose another --out")
    plan = EvalPlan(out_dir=out_dir, runs=args.runs, jobs=args.jobs, engine=engine, ray_address=address,
                    ray_retries=settings.eval.ray_retries,
                    base_seed=settings.sim.seed if settings.sim.seed is not None else 0,
                    child_args=_forwarded(args, settings.loop.store), record=getattr(args, "record", None),
                    suite_name=suite_name, task_file=task_file, library=library, store=settings.loop.store,
                    fixed_layout=judged_suite(task_file))
    pace = f"{plan.jobs} at a time" if engine == "local" else "one Ray task each"
    print(f"eval: {plan.runs} run(s), {pace}, into {out_dir}"
          + (f"; suite {suite_name} ({task_file})" if task_file else "")
          + f"; each run's library starts from {library or 'the seed skills only'}"
          + ("" if plan.store else " and gains no skill (--no-store: verified skills are not stored)"),
          file=err, flush=True)
    from rvlab.runs.ray_engine import EngineUnavailable, run_eval_ray

    try:
        outcomes = (run_eval_ray if plan.engine == "ray" else run_eval)(plan, err)
    except EngineUnavailable as exc:  # e.g. no cluster at --address: nothing ran
        print(terminal_text(f"rvlab: error: {exc}"), file=err)
        return 1
    run_dirs = [Path(d) for o in outcomes for d in o.run_dirs]
    # 3 = the run finished and no task succeeded: a data point of the evaluation, not a failed run
    failed = [o for o in outcomes if o.exit_code not in (0, 3)]
    if not run_dirs:
        print(f"rvlab: error: no run produced a run directory; see {out_dir}/run-*/stderr.log", file=err)
        return 1
    sets = [RunSet.load(run_dirs, sources=[out_dir], origin=read_eval_info(out_dir))]
    files = write_report(sets, out_dir)
    print(f"wrote {files.markdown} and {len(files.plots)} plot(s)", file=err)
    extra = {"eval": {"dir": str(out_dir), "suite": sets[0].suite, "library": plan.library_choice,
                      "store": plan.store, "runs": [
        {"index": o.index, "seed": o.seed, "home": o.home, "exit_code": o.exit_code, "duration_s": o.duration_s,
         "run_dirs": o.run_dirs} for o in outcomes]}}
    _print_result(files, sets, args.json, out, extra)
    if failed:
        print(f"rvlab: {len(failed)} of {len(outcomes)} run(s) exited non-zero: "
              + ", ".join(f"run {o.index} ({o.exit_code})" for o in failed), file=err)
        return 1
    return 0
