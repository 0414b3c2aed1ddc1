"""`rvlab skills verify`: re-run stored versions on the tasks they were learned for (`rvlab.tasks.reverify`).

It lives above the library because judging a task needs its checks (`rvlab.goals.vocabulary`) and the scene's
geometry rules, which the library layer must not import. Output as the other `skills` commands: a line per
version on stderr as it finishes, a summary (or one JSON document with `--json`) on stdout; exit 1 when a
version failed on a layout it could be re-targeted to.
"""

from __future__ import annotations

import argparse
from typing import Any

from rvlab.library.commands import _command, _emit, _progress, _usage
from rvlab.library.store import SkillLibrary


def _check_verify(args: argparse.Namespace) -> None:
    if args.all == bool(args.name):
        raise _usage("give one skill NAME[@V] or --all")
    if args.seeds < 0 or args.seeds > 100:
        raise _usage(f"--seeds must be 0..100 (got {args.seeds})")


@_command(_check_verify)
def cmd_skills_verify(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.tasks.reverify import FAILED, reverify

    records = list(lib.list()) if args.all else [lib.get(args.name)]
    seeds = list(range(1, args.seeds + 1))
    total, done = len(records), [0]

    def report(result: Any) -> None:
        done[0] += 1
        _progress(f"[{done[0]}/{total}] {result.ref}: {result.summary()}")

    results = reverify(lib, records, settings, seeds, args.seed, on_result=report)
    failed = [r.ref for r in results if r.status == FAILED]
    if getattr(args, "json", False):
        _emit({"seed": args.seed, "seeds": seeds, "results": [
            {**r.to_dict(), "name": r.ref.split("@")[0], "version": int(r.ref.split("@")[1]),
             "ok": None if r.skipped else r.status != FAILED,
             "error": next((f"{x.layout}: {x.reason}" for x in r.layouts if x.status == FAILED), None)}
            for r in results]})
    else:
        count = {s: sum(1 for r in results if r.status == s) for s in ("passed", FAILED, "not re-targetable", "skipped")}
        where = f"their learned layouts and {len(seeds)} re-targeted seeds" if seeds else "their learned layouts"
        print(f"{count['passed']} passed, {count[FAILED]} failed, {count['not re-targetable']} not re-targetable, "
              f"{count['skipped']} skipped on {where} (skills without a learned task: seed {args.seed})"
              + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0
