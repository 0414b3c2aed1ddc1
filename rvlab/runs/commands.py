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


def _usage(message: str) -> Exception:
    from rvlab.cli import UsageError

    return UsageError(message)


def _load_sets(run_dirs: list[str], compare: list[str] | None) -> list[Any]:
    from rvlab.runs.metrics import RunSet
    from rvlab.runs.rundir import RunDirError, expand_run_dirs

    try:
        groups = [expand_run_dirs(run_dirs)] + ([expand_run_dirs(compare)] if compare else [])
    except RunDirError as exc:
        raise _usage(str(exc)) from None
    sets = [RunSet.load(paths) for paths in groups]
    if len(sets) == 2:
        for i, s in enumerate(sets):
            s.label = f"{chr(65 + i)}: {s.label}"
    return sets


def _print_result(files: Any, sets: list[Any], as_json: bool, out: TextIO, extra: dict[str, Any] | None = None) -> None:
    from rvlab.runs.report import aggregate_table

    if as_json:
        print(json.dumps(files.data | (extra or {}), default=str), file=out)
        return
    print(aggregate_table(sets), file=out)
    print(f"\nreport: {files.markdown}", file=out)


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


def _forwarded(args: argparse.Namespace) -> list[str]:
    """The flags each child run gets as given (unset ones are left to the child's own settings layers)."""
    flags = [("--llm", "llm"), ("--model", "model"), ("--replay", "replay"), ("--scene", "scene"),
             ("--retries", "retries"), ("--tasks", "tasks"), ("--qdrant-url", "qdrant_url")]
    out: list[str] = []
    for flag, name in flags:
        value = getattr(args, name, None)
        if value is not None:
            out += [flag, str(value)]
    return out


def cmd_eval(args: argparse.Namespace, settings: Settings, out: TextIO | None = None,
             err: TextIO | None = None) -> int:
    from rvlab.runs.evaluate import EvalPlan, run_eval
    from rvlab.runs.metrics import RunSet
    from rvlab.runs.report import write_report

    out, err = out or sys.stdout, err or sys.stderr

    if args.runs < 1:
        raise _usage("--runs must be at least 1")
    if args.jobs < 1:
        raise _usage("--jobs must be at least 1")
    if getattr(args, "library", None):
        print("rvlab: note: --library is ignored by eval: every run starts from a fresh library of its own", file=err)
    out_dir = Path(args.out).expanduser() if args.out else \
        settings.home_dir / "evals" / time.strftime("%Y%m%d-%H%M%S")
    if (out_dir / "eval.json").exists() or (out_dir / "run-1").exists():
        raise _usage(f"{out_dir} already holds an evaluation; choose another --out")
    plan = EvalPlan(out_dir=out_dir, runs=args.runs, jobs=args.jobs,
                    base_seed=settings.sim.seed if settings.sim.seed is not None else 0,
                    child_args=_forwarded(args), record=getattr(args, "record", None))
    print(f"eval: {plan.runs} run(s), {plan.jobs} at a time, into {out_dir}", file=err, flush=True)
    outcomes = run_eval(plan, err)
    run_dirs = [Path(d) for o in outcomes for d in o.run_dirs]
    failed = [o for o in outcomes if o.exit_code != 0]
    if not run_dirs:
        print(f"rvlab: error: no run produced a run directory; see {out_dir}/run-*/stderr.log", file=err)
        return 1
    sets = [RunSet.load(run_dirs)]
    files = write_report(sets, out_dir)
    print(f"wrote {files.markdown} and {len(files.plots)} plot(s)", file=err)
    extra = {"eval": {"dir": str(out_dir), "runs": [
        {"index": o.index, "seed": o.seed, "home": o.home, "exit_code": o.exit_code, "duration_s": o.duration_s,
         "run_dirs": o.run_dirs} for o in outcomes]}}
    _print_result(files, sets, args.json, out, extra)
    if failed:
        print(f"rvlab: {len(failed)} of {len(outcomes)} run(s) exited non-zero: "
              + ", ".join(f"run {o.index} ({o.exit_code})" for o in failed), file=err)
        return 1
    return 0
