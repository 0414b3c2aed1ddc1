"""`rvlab --auto`: the learning loop without a screen.

Progress goes to stderr as it happens; the per-task table (like the reference report's) goes to stdout, or
with `--json` to stderr while stdout carries exactly one JSON summary, so pipelines can parse it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Mapping, TextIO

from rvlab import events as ev
from rvlab.agents.llm.base import backend_label, backend_line
from rvlab.approval import AutoApproval
from rvlab.config import Settings
from rvlab.textsafe import terminal_text


class Progress:
    """Readable one-line progress per step of the loop, on stderr."""

    def __init__(self, out: TextIO | None = None) -> None:
        self.out = out if out is not None else sys.stderr  # read at call time: pytest and callers swap sys.stderr

    def __call__(self, event: ev.Event) -> None:
        line = self.describe(event)
        if line:  # names, descriptions, errors and logs in it come from models, skills and task files
            print(terminal_text(line), file=self.out, flush=True)

    @staticmethod
    def describe(event: ev.Event) -> str | None:
        t = f"[task {event.task_id + 1}]"
        if isinstance(event, ev.RunStarted):
            return f"run {event.run_id}: backend {event.backend}, scene {event.scene}, seed {event.seed}"
        if isinstance(event, ev.ProposalReady):
            p = event.proposal
            line = f"{t} proposed {p.get('name')!r} (difficulty {p.get('difficulty')}): {p.get('description')}"
            if p.get("checks"):  # the goal said back, so a log shows what will be verified, not only the words
                from rvlab.goals.readback import readback

                line += f"\n{t} reads: {readback(p['checks'])}"
            return line
        if isinstance(event, ev.CodeReady):
            note = f" - rejected before running: {event.problems[0]}" if event.problems else ""
            if event.reused:
                return f"{t} attempt {event.attempt}: reused, not planned: {event.reused} (no planner call){note}"
            return f"{t} attempt {event.attempt}: code ready ({len(event.code.splitlines())} lines){note}"
        if isinstance(event, ev.ExecutionFinished):
            r = event.result
            err = r.get("error") or {}
            detail = f": {err.get('type')}: {err.get('message')}" if err else ""
            return (f"{t} attempt {event.attempt}: ran in {r.get('wall_time_s', 0):.2f} s wall / "
                    f"{r.get('sim_time_s', 0):.1f} s sim, ended {r.get('ended')}{detail}")
        if isinstance(event, ev.VerdictReady):
            v = event.verdict
            missed = [s for s in v.get("subgoals") or [] if s.get("reached") is False]
            where = (f"; sub-goals not reached: {', '.join(str(s['index']) + ' ' + s['obj'] for s in missed)}"
                     if missed and not v["success"] else "")
            return f"{t} attempt {event.attempt}: {'SUCCESS' if v['success'] else 'failure'} - {v.get('reason')}{where}"
        if isinstance(event, ev.SkillStored):
            return f"{t} stored skill {event.name}@{event.version}"
        if isinstance(event, ev.LLMCalled):
            return (f"{t} {event.role}: {event.prompt_tokens}+{event.completion_tokens} tokens, "
                    f"{event.latency_s:.2f} s ({backend_label(event.backend, event.model)})")
        if isinstance(event, ev.Notice):
            return f"{event.level}: {event.text}"
        return None


def _result(task: Mapping[str, Any]) -> str:
    if task["skipped"]:
        return "skipped"
    text = "success" if task["success"] else ("invalid task" if task.get("ended") == "invalid_task" else "failed")
    if task.get("unstored"):
        text += " (NOT STORED)"
    return text + " (critic-only)" if task.get("critic_only") else text


def _fmt_bool(value: Any) -> str:
    return "-" if value is None else ("yes" if value else "no")


def format_table(summary: dict[str, Any]) -> str:
    header = ["#", "task", "diff", "attempts", "LLM calls", "tokens", "LLM s", "exec s", "checks", "critic", "result",
              "skill"]
    rows = []
    for i, t in enumerate(summary["tasks"], 1):
        rows.append([str(i), t["name"][:32], str(t["difficulty"]), str(t["attempts"]), str(t["llm_calls"]),
                     str(t["prompt_tokens"] + t["completion_tokens"]), f"{t['llm_latency_s']:.1f}",
                     f"{t['exec_wall_s']:.1f}", _fmt_bool(t["checks_passed"]), _fmt_bool(t["critic_success"]),
                     _result(t), t["skill"] or "-"])
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    failures = [(i, t) for i, t in enumerate(summary["tasks"], 1) if t.get("failure") and not t["success"]]
    if failures:
        lines.append("")
        lines += [f"#{i} {t['name']}: {t['failure'][:160]}" for i, t in failures]
    lines.append("")
    lines.append("backend " + backend_line(summary["backend"], summary.get("backend_description", ""),
                                           summary.get("model", "")))
    lines.append(f"success {summary['success_rate']:.0%}, first attempt {summary['first_attempt_rate']:.0%}, "
                 f"mean attempts {summary['mean_attempts']:.2f}, tokens {summary['tokens_total']}, "
                 f"LLM {summary['llm_latency_s']:.1f} s, execution {summary['exec_wall_s']:.1f} s, "
                 f"wall {summary['wall_s']:.1f} s, critic/check disagreements {summary['disagreements']}")
    by = summary.get("verified_by") or {}
    if by.get("critic"):  # said apart: a critic-only success is a small model's word, not a check's
        lines.append(f"succeeded: {by.get('checks', 0)} by checks, {by['critic']} by the critic alone (critic-only)")
    c = summary.get("composition")
    if c and c.get("learned"):
        lines.append(f"library: {c['composed']} of {c['learned']} learned skills call a learned skill, call trees up "
                     f"to {c['max_depth']} levels")
    r = summary.get("solved_by_reuse")
    if r and r.get("verified"):
        lines.append(f"reuse: {r['by_composed_skill'] + r['by_existing_skill']} of {r['verified']} verified tasks "
                     f"solved by a composed skill ({r['by_composed_skill']}) or an existing one "
                     f"({r['by_existing_skill']}, nothing new stored)")
        if r.get("directly"):
            lines.append(f"direct reuse: {r['directly']} of {r['verified']} verified tasks with no planner call")
    if summary.get("llm_time"):
        from rvlab.agents.llm.timing import describe_llm_time

        lines.append(describe_llm_time(summary["llm_time"]))
    return "\n".join(lines)


def library_composition(library: Any) -> dict[str, Any] | None:
    """The library's composition figures after the run (`rvlab.library.composition`), None if unreadable."""
    from rvlab.library.composition import composition
    from rvlab.library.errors import LibraryError

    try:
        return composition(library).to_dict()
    except (LibraryError, OSError):
        return None


def json_summary(summary: dict[str, Any]) -> dict[str, Any]:
    keys = ("name", "success", "attempts", "llm_calls", "prompt_tokens", "completion_tokens", "llm_latency_s",
            "exec_wall_s", "exec_sim_s", "checks_passed", "critic_success", "skill", "checks_origin", "critic_only",
            "failure", "scene", "seed", "same_as", "calls_learned", "reused", "reuse_verified")
    return {
        "backend": summary["backend"], "model": summary["model"], "run_id": summary["run_id"],
        "tasks": [{k: t[k] for k in keys} | {"first_attempt_success": t["first_attempt_success"],
                                              "skipped": t["skipped"], "difficulty": t["difficulty"]}
                  for t in [{k: None for k in keys} | t for t in summary["tasks"]]],
        "success_rate": summary["success_rate"], "first_attempt_rate": summary["first_attempt_rate"],
        "verified_by": summary.get("verified_by"),
        "mean_attempts": summary["mean_attempts"], "tokens_total": summary["tokens_total"],
        "disagreements": summary["disagreements"], "wall_s": summary["wall_s"],
        "task_file": summary.get("task_file"), "stopped": summary.get("stopped"),
        "finished_early": summary.get("finished_early"),
        "unstored": summary.get("unstored") or [],
        "llm_latency_s": summary.get("llm_latency_s"), "llm_time": summary.get("llm_time"),
        "composition": summary.get("composition"), "solved_by_reuse": summary.get("solved_by_reuse"),
    }


def exit_status(summary: Mapping[str, Any], min_success: float = 0.0, bar: str = "") -> tuple[int, str]:
    """The exit status of a finished headless run and why (the rule is in README.md, "Using it", Headless):
    1 when an error stopped it early, a verified skill could not be stored, or the success rate is below
    `--min-success`; else 3 when tasks ran and none succeeded; else 0. (2 is a usage error or a library in
    use by another process, 130 an interrupt; both end before a summary.) `bar` says where the success rate to
    reach came from, when no flag set it (default: `--min-success R`)."""
    tasks = summary.get("tasks") or []
    if summary.get("stopped"):
        return 1, f"the run stopped early: {summary['stopped']}"
    unstored = summary.get("unstored") or []
    if unstored:
        return 1, (f"{len(unstored)} verified skill(s) could not be stored; their code is kept in the run "
                   "directory (the error lines above give the command that adds each)")
    if min_success and summary.get("success_rate", 0.0) < min_success:
        return 1, (f"success rate {summary.get('success_rate', 0.0):.0%} is below "
                   f"{bar or f'--min-success {min_success:.0%}'}")
    if tasks and not any(t.get("success") for t in tasks):
        return 3, f"no task succeeded ({len(tasks)} task(s))"
    return 0, ""


def resume_command(run_dir: Path) -> str:
    """The command that continues an interrupted run (its recorded settings come with it, so nothing else is
    needed), quoted for a POSIX shell."""
    import shlex

    return f"rvlab --auto --resume {shlex.quote(str(run_dir))}"


def run_headless(settings: Settings, as_json: bool = False, out: TextIO | None = None, err: TextIO | None = None,
                 resume: str | None = None, overrides: Mapping[str, Any] | None = None,
                 given: list[Any] | None = None, bar: str = "") -> int:
    """Run the loop without a screen. With `resume` (a run directory) continue that session instead: its
    recorded settings are used, with `overrides` (dotted keys from explicit flags) on top. `given`: tasks
    from a person (`rvlab solve`) instead of the curriculum; `loop.task_file` does the same from a file.
    `bar`: where `loop.min_success` came from when no flag set it (see `exit_status`)."""
    out, err = out if out is not None else sys.stdout, err if err is not None else sys.stderr  # at call time
    from rvlab.agents.llm.base import LLMError
    from rvlab.library.errors import LibraryError, LibraryLocked
    from rvlab.library.store import SkillLibrary
    from rvlab.loop import build_session

    progress = Progress(err)
    notify = lambda text: print(terminal_text(text), file=err, flush=True)  # noqa: E731
    n_tasks = settings.loop.tasks
    if given is not None:
        n_tasks = len(given)
    holder = None  # holds the library (its lock) from before the first task to the end of the run
    try:
        if resume:
            from rvlab.runs.resume import ResumeError, open_resumed_session
            from rvlab.runs.rundir import RunDirError

            try:
                session, plan = open_resumed_session(Path(resume), progress, AutoApproval(), current=settings,
                                                     overrides=overrides, notify=notify)
            except (ResumeError, RunDirError) as exc:
                print(terminal_text(f"rvlab: error: {exc}"), file=err)
                return 2
            print(terminal_text(plan.describe()), file=err, flush=True)
            settings, n_tasks = session.settings, plan.remaining
            try:
                holder = session.library.hold(settings.library.lock_wait_s, notify)
            except LibraryError:
                session.close()
                raise
        else:
            from rvlab.preflight import PreflightError, check_run

            try:  # before the run directory exists: a run refused for bad input leaves nothing behind
                check_run(settings)
            except PreflightError as exc:
                print(terminal_text(f"rvlab: error: {exc}"), file=err)
                return 2
            holder = _hold_library(SkillLibrary.from_settings(settings), settings, notify,
                                   given is not None or bool(settings.loop.task_file), n_tasks)
            try:
                session = build_session(settings, progress, AutoApproval(), notify=notify)
            except BaseException:
                if holder is not None:
                    holder.close()
                raise
            if given is not None:
                session.loop.given = given
    except LibraryLocked as exc:
        print(terminal_text(f"rvlab: error: {exc}"), file=err)
        return exc.exit_status
    except (LLMError, LibraryError) as exc:
        print(terminal_text(f"rvlab: error: {exc}"), file=err)
        return 1
    for line in (holder if holder is not None else session.library).damaged():
        notify(f"rvlab: warning: {line}")  # not served: the run would learn (and store) it again unawares
    try:
        print(f"run directory: {session.recorder.dir}", file=err, flush=True)
        summary = session.loop.run(n_tasks)
    except LLMError as exc:
        print(terminal_text(f"rvlab: error: {exc}"), file=err)
        summary = session.loop.final_summary  # written with the reason; the table still shows what was done
        if summary is None:
            return 1
    except KeyboardInterrupt:
        session.loop.cancel()
        print("rvlab: interrupted; the world was restored and the library is consistent; to go on: "
              f"{resume_command(session.recorder.dir)}", file=err)
        return 130
    finally:
        composed = library_composition(session.library)
        session.close()
        if holder is not None:
            holder.close()
    summary["composition"] = composed
    from rvlab.runs.reuse import solved_by_reuse

    summary["solved_by_reuse"] = solved_by_reuse(summary["tasks"], composed)
    table = terminal_text(format_table(summary))  # task names, failures and models' words are in it
    code, why = exit_status(summary, settings.loop.min_success, bar)
    if as_json:
        print(table, file=err)
        print(json.dumps(json_summary(summary) | {"exit_code": code, "exit_reason": why,
                                                   "run_dir": str(session.recorder.dir),
                                                   # False: --no-store, verified skills were not stored
                                                   "store": session.settings.loop.store}), file=out)
    else:
        print(table, file=out)
    if why:
        print(terminal_text(f"rvlab: {why}"), file=err)
    return code


def _hold_library(library: Any, settings: Settings, notify: Any, given: bool, n_tasks: int) -> Any:
    """The library held from before the first task (a run refused for a busy library is refused before anything
    runs), or None when the run does not need it held: with `loop.store = false` nothing is written to the
    index, so a one-task run that may be direct reuse opens it (and waits for the embedding model) only when
    it searches. The model loads in the background from the start when the first task will search
    (`rvlab.loop.attempts.searches_first`), and in a run of several tasks, where a later task's search would
    otherwise wait for the whole load instead of overlapping it with the first task."""
    from rvlab.loop.attempts import searches_first

    warm = n_tasks > 1 or searches_first(settings.loop.reuse, given, library.list())
    if not warm and not settings.loop.store:
        return None
    return library.hold(settings.library.lock_wait_s, notify, warm=warm)


def cmd_auto(args: argparse.Namespace, settings: Settings) -> int:
    overrides = None
    if args.resume:
        from rvlab.usage import settings_overrides

        overrides = settings_overrides(args)  # only flags given now override the run's recorded settings
    elif settings.loop.task_file:
        from rvlab.usage import UsageError
        from rvlab.tasks.given import load_runnable
        from rvlab.tasks.taskfile import TaskFileError

        try:  # checked before anything starts, so a typo costs one line
            task_file = load_runnable(settings.loop.task_file, settings.sim.scene, settings.sim.seed,
                                      settings.loop.scene_reset)
        except TaskFileError as exc:
            raise UsageError(str(exc)) from None
        settings.loop.task_file = str(task_file.path)
        if getattr(args, "tasks", None) is None:
            settings.loop.tasks = len(task_file.tasks)
        if args.dry_run:
            return preview_given(settings, task_file.tasks[:settings.loop.tasks], as_json=args.json)
    if getattr(args, "dry_run", False):
        from rvlab.usage import UsageError

        raise UsageError("--dry-run: give --task-file FILE (or use `rvlab solve TEXT --dry-run`)")
    return run_headless(settings, as_json=args.json, resume=args.resume, overrides=overrides)


def cmd_solve(args: argparse.Namespace, settings: Settings) -> int:
    """`rvlab solve "TEXT"`: one task from a person, exactly like a curriculum task; exit 1 unless it succeeds."""
    from rvlab.agents.curriculum import user_task_name
    from rvlab.usage import UsageError
    from rvlab.tasks.taskfile import TASK_NAME_RE, TaskSpec

    text = " ".join(str(args.text).split())
    if not text:
        raise UsageError("TEXT: the task is empty; say what to do, e.g. \"put cube_red in the box\"")
    name = args.name or user_task_name(text, ())
    if not TASK_NAME_RE.match(name):
        raise UsageError(f"--name: {name!r} must be snake_case (a-z, 0-9, _), 3-60 characters, starting with a letter")
    checks = None if args.checks is None else _checks_flag(args.checks, settings)
    settings.loop.task_file = ""
    spec = TaskSpec(name=name, description=text, checks=checks, scene=settings.sim.scene, seed=settings.sim.seed)
    if args.dry_run:
        return preview_given(settings, [spec], as_json=args.json)
    bar = ""
    if settings.loop.min_success == 0.0:  # the one task must succeed; said as solve's rule, not a flag's
        settings.loop.min_success, bar = 1.0, "100%: `rvlab solve` fails unless its task succeeds"
    return run_headless(settings, as_json=args.json, given=[spec], bar=bar)


def _checks_flag(text: str, settings: Settings) -> list[dict[str, Any]]:
    """`solve --checks JSON` -> the checks, refused as a usage error (before anything runs) when they are no
    JSON list of checks, name a check, argument or object the scene does not have, or cannot hold together in
    the layout the task starts from."""
    from rvlab.usage import UsageError
    from rvlab.nesting import NestingError, loads_json
    from rvlab.preflight import PreflightError, check_scene
    from rvlab.tasks.given import check_problems

    try:
        checks = loads_json(text)
    except NestingError as exc:
        raise UsageError(f"--checks: {exc}") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"--checks: not valid JSON ({exc.msg} at column {exc.colno})") from None
    if isinstance(checks, dict):
        checks = [checks]
    if not isinstance(checks, list) or not all(isinstance(c, dict) for c in checks):
        raise UsageError('--checks: must be a JSON list of checks, e.g. [{"check": "in_box", "obj": "cube_red"}]')
    try:
        check_scene(settings)
    except PreflightError as exc:
        raise UsageError(str(exc)) from None
    problems = check_problems(checks, settings.sim.scene, settings.sim.seed)  # the one task starts at the layout
    if problems:
        raise UsageError(f"--checks: {problems[0]}")
    return checks


def preview_given(settings: Settings, specs: list[Any], as_json: bool = False, out: TextIO | None = None,
                  err: TextIO | None = None) -> int:
    """`--dry-run`: the checks (and sub-goals) each task would run with, derived exactly as a run derives them,
    without planning or running anything. Exit 0 when every task has valid checks, 1 otherwise."""
    out, err = out if out is not None else sys.stdout, err if err is not None else sys.stderr
    from rvlab.agents.decompose import decompose
    from rvlab.agents.llm import make_backend
    from rvlab.agents.llm.base import LLMError
    from rvlab.sim.scene import SceneError
    from rvlab.sim.world import World
    from rvlab.tasks.given import ORIGIN_WORDS, describe_checks, prepare
    from rvlab.usage import UsageError

    try:
        llm = make_backend(settings, lambda text: print(terminal_text(text), file=err, flush=True))
    except LLMError as exc:
        print(terminal_text(f"rvlab: error: {exc}"), file=err)
        return 1
    results = []
    worlds: dict[tuple[str, int | None], Any] = {}
    try:
        for spec in specs:
            key = (spec.scene or settings.sim.scene, spec.seed if spec.seed is not None else settings.sim.seed)
            if key not in worlds:
                worlds[key] = World(key[0], seed=key[1])
            obs = worlds[key].observation()
            given = prepare(spec, obs, llm=llm, settings=settings)
            checks = given.proposal.checks if given.proposal is not None else []
            subgoals = decompose(checks, obs).to_dict() if checks else {"subgoals": [], "notes": []}
            results.append({"name": spec.name, "description": spec.description, "scene": key[0], "seed": key[1],
                            "checks_origin": given.checks_origin, "critic_only": given.critic_only,
                            "valid": given.proposal is not None, "problems": given.problems, "checks": [dict(c) for c in checks],
                            "repairs": list(given.proposal.repairs) if given.proposal is not None else [],
                            "decomposition": subgoals, "readback": given.readback, "selected": given.selected,
                            "tokens": sum(c.response.prompt_tokens + c.response.completion_tokens for c in given.calls),
                            "llm_calls": len(given.calls)})
            mended = given.proposal.repairs if given.proposal is not None else []
            line = (f"{spec.name}: checks {ORIGIN_WORDS[given.checks_origin]}: {describe_checks(checks)}"
                    + (f" (mended: {'; '.join(mended)})" if mended else "") if checks else
                    f"{spec.name}: {'critic-only (no checks)' if given.proposal is not None else 'cannot run'}"
                    + (f": {'; '.join(given.problems[:2])}" if given.problems else ""))
            print(terminal_text(line), file=err if as_json else out, flush=True)
            for said in ([f"reads: {given.readback}"] if given.readback else []) + given.selected:
                print(terminal_text(f"  {said}"), file=err if as_json else out)
            for sub in subgoals["subgoals"]:
                print(terminal_text(f"  {sub['index']}. {sub['text']}"), file=err if as_json else out)
    except LLMError as exc:
        print(terminal_text(f"rvlab: error: {exc}"), file=err)
        return 1
    except SceneError as exc:  # a task's scene file that does not parse: its one line, as a run says it
        raise UsageError(str(exc)) from None
    finally:
        for world in worlds.values():
            world.close()
        close = getattr(llm, "close", None)
        if close is not None:
            close()
    if as_json:
        print(json.dumps({"backend": llm.name, "tasks": results}), file=out)
    return 0 if all(r["valid"] and r["checks"] for r in results) else 1
