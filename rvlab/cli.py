"""The `rvlab` command: argument parsing only. Every handler lives in the core and is imported lazily,
so `rvlab --help` and `rvlab scene list` stay fast (no torch, no pybullet until needed).

Handlers have the signature `handler(args: argparse.Namespace, settings: Settings) -> int`.
Exit status: 0 success, 1 the operation failed, 2 usage error.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from rvlab import __version__
from rvlab.choices import BACKENDS, EVAL_ENGINES, NAME_KINDS, SHELLS
from rvlab.usage import FLAG_SETTINGS, UsageError, settings_overrides


SCENE_HELP = "scene name (see `rvlab scene list`) or the path of a scene .toml"
JSON_HELP = "print one JSON document on stdout instead of text (messages and progress stay on stderr)"


def _json_anywhere(parser: argparse.ArgumentParser) -> None:
    """`--json` may come before or after the subcommand (`rvlab --json skills list`): the subcommands' own
    `--json` must not reset the top-level one, and every `--json` gets the same help."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                for inner in sub._actions:
                    if inner.dest == "json":
                        inner.default = argparse.SUPPRESS
                        inner.help = inner.help or JSON_HELP
                _json_anywhere(sub)


def _common(parser: argparse.ArgumentParser, top: bool = False) -> None:
    """Options every command accepts, before or after the subcommand.

    Subparsers use SUPPRESS defaults so a value given before the subcommand is not overwritten.
    """
    default = None if top else argparse.SUPPRESS
    parser.add_argument("--home", metavar="DIR", default=default, help="data directory (library, runs); env RVLAB_HOME")
    parser.add_argument("--library", metavar="DIR", default=default, help="skill library directory (default HOME/library)")
    parser.add_argument("--qdrant-url", metavar="URL", default=default, help="use a Qdrant server instead of embedded local mode")


def _llm_options(parser: argparse.ArgumentParser, top: bool = False) -> None:
    default = None if top else argparse.SUPPRESS
    parser.add_argument("--llm", choices=list(BACKENDS), default=default,
                        help="LLM backend (default auto: Ollama if a server answers, else the scripted stand-in)")
    parser.add_argument("--model", metavar="M", default=default, help="model for every role without its own model")
    parser.add_argument("--record", metavar="FILE", default=default, help="record every LLM exchange as JSON lines")
    parser.add_argument("--replay", metavar="FILE", default=default, help="recording to play back with --llm replay")
    parser.add_argument("--scene", metavar="NAME|FILE", default=default, help=SCENE_HELP)
    parser.add_argument("--seed", metavar="N", type=int, default=default,
                        help="seed for the scene layout (default: the layout as written in the scene file)")
    parser.add_argument("--retries", metavar="N", type=int, default=default, help="attempts per task")
    parser.add_argument("--tasks", metavar="N", type=int, default=default, help="number of tasks to run")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rvlab",
        description="A terminal lab for autonomous robot skill learning on a simulated Franka Panda. "
        "With no command, opens the interactive lab.",
    )
    parser.add_argument("--version", action="version", version=f"rvlab {__version__}")
    _common(parser, top=True)
    _llm_options(parser, top=True)
    parser.add_argument("--auto", action="store_true", help="run the learning loop headless (no screen)")
    parser.add_argument("--json", action="store_true",
                        help="with --auto: end with one JSON summary on stdout (with a command: as its --json)")
    parser.add_argument("--min-success", metavar="R", type=float, default=None,
                        help="with --auto: exit non-zero if the success rate is below R")
    parser.add_argument("--resume", metavar="RUN_DIR", default=None, help="continue an interrupted run")
    parser.add_argument("--task-file", metavar="FILE", default=None,
                        help="with --auto: run the tasks of a task file or suite (TOML/JSON; see README, "
                        "'Tasks from people') instead of the curriculum; --tasks N runs the first N")
    parser.add_argument("--dry-run", action="store_true",
                        help="with --task-file: only show the checks (and sub-goals) each task would run with")
    parser.add_argument("--no-store", action="store_true", default=None,
                        help="verify skills but do not store them in the library")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def add(name: str, help_text: str, **kw) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text, **kw)
        _common(p)
        return p

    # scene
    scene = add("scene", "list and inspect scenes")
    scene_sub = scene.add_subparsers(dest="scene_command", metavar="ACTION", required=True)
    p = scene_sub.add_parser("list", help="list available scenes")
    _common(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.sim.commands:cmd_scene_list")
    p = scene_sub.add_parser("show", help="show a scene's objects and poses")
    _common(p)
    p.add_argument("name", nargs="?", default=None, metavar="NAME|FILE", help=SCENE_HELP + " (default: sim.scene)")
    p.add_argument("--seed", type=int, default=None, metavar="N", help="show the layout this seed gives")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.sim.commands:cmd_scene_show")

    # bench
    bench = add("bench", "benchmarks that print figures")
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="WHAT", required=True)
    p = bench_sub.add_parser("motion", help="pick-and-place accuracy and speed of the simulated Panda")
    _common(p)
    p.add_argument("--trials", type=int, default=100, metavar="N", help="pick-and-place trials (default 100)")
    p.add_argument("--speed", type=float, default=None, metavar="S",
                   help="scale of the arm's velocity/acceleration/jerk limits, 0 < S <= 1 (default sim.speed)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the trial layouts (default 0)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.bench.motion:cmd_bench_motion")
    p = bench_sub.add_parser("sandbox", help="sandbox worker start, call overhead and kill/restore latency")
    _common(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.bench.sandbox:cmd_bench_sandbox")
    p = bench_sub.add_parser("library", help="embedding, query and reindex times")
    _common(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.bench.library:cmd_bench_library")
    p = bench_sub.add_parser("soak", help="many mixed hostile and normal attempts through one sandbox runner: "
                             "crashes, leaked processes and descriptors, RSS growth (minutes)")
    _common(p)
    p.add_argument("--attempts", type=int, default=1000, metavar="N", help="attempts to run (default 1000)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the attempt mix (default 0)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.bench.soak:cmd_bench_soak")
    p = bench_sub.add_parser("planner", help="the goal solver on generated goals: solved share, unsatisfiable share, "
                             "silent failures, time per goal, and M draws executed with the seed skill in physics")
    _common(p)
    p.add_argument("--draws", type=int, default=2000, metavar="N", help="goals to draw and solve (default 2000)")
    p.add_argument("--execute", type=int, default=100, metavar="M",
                   help="solved draws also run in the sandbox with the seed skill (default 100; 0: none)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the draws (default 0)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.bench.planner:cmd_bench_planner")
    p = bench_sub.add_parser("words", help="generated phrasings of generated goals derived into checks as `rvlab "
                             "solve TEXT --dry-run` does, judged on the solver's prediction: meant, wrong, refused")
    _common(p)
    p.add_argument("--draws", type=int, default=40, metavar="N", help="goals to draw (default 40)")
    p.add_argument("--phrasings", type=int, default=2, metavar="K", help="phrasings of each goal (default 2)")
    p.add_argument("--seed", type=int, default=0, metavar="N", dest="draw_seed", help="seed of the draws (default 0)")
    p.add_argument("--scenes", default="tabletop,six_cubes,cubes_and_cylinders,workshop", metavar="A,B",
                   help="scenes to draw on (default all four)")
    p.add_argument("--examples", type=int, default=5, metavar="N", help="wrong derivations to show (default 5)")
    p.add_argument("--max-checks", type=int, default=0, metavar="N",
                   help="only goals of at most N checks, the size of an everyday request (default 0: any)")
    p.add_argument("--no-rules", action="store_true",
                   help="derive every phrasing by the model, the phrase rules skipped (the generated phrasings are "
                        "the rules' own forms, so with them the model is rarely asked)")
    for flag, meta, text in (("--llm", None, "LLM backend of the words role (default llm.backend)"),
                             ("--model", "M", "model for every role without its own"),
                             ("--record", "FILE", "record every LLM exchange as JSON lines"),
                             ("--replay", "FILE", "recording to play back with --llm replay (the same flags)")):
        p.add_argument(flag, default=argparse.SUPPRESS, help=text, metavar=meta,
                       **({"choices": list(BACKENDS)} if flag == "--llm" else {}))
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.bench.words:cmd_bench_words")
    p = bench_sub.add_parser("solve", help="`rvlab solve TEXT --no-store` from process start, phase by phase: "
                             "start, first attempt, the attempt, total, CPU (a copy of the library)")
    _common(p)
    p.add_argument("text", nargs="?", default="put cube_red in the box", metavar="TEXT",
                   help='the task in words (default "put cube_red in the box")')
    p.add_argument("--seeds", action="store_true", help="a new library of the seed skills instead of --library's")
    p.add_argument("--runs", type=int, default=3, metavar="N", help="timed runs after one warm-up (default 3)")
    p.add_argument("--llm", choices=list(BACKENDS), default="scripted",
                   help="LLM backend of the runs (default scripted: no model call is timed)")
    p.add_argument("--scene", default=None, metavar="NAME|FILE", help=SCENE_HELP + " (default sim.scene)")
    p.add_argument("--imports", action="store_true",
                   help="run under python -X importtime and name the heavy modules each run imported")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.bench.solve:cmd_bench_solve")

    # exec
    p = add("exec", "run a skill file in the sandbox against a fresh scene")
    p.add_argument("file", metavar="SKILL.py", help="a skill file: a run(robot, ...) function and SKILL_METADATA")
    p.add_argument("--kwargs", metavar="JSON", default="{}",
                   help='keyword arguments for run() as a JSON object, e.g. \'{"obj": "cube_red"}\' (default {})')
    p.add_argument("--scene", default=None, metavar="NAME|FILE", help=SCENE_HELP + " (default sim.scene)")
    p.add_argument("--seed", type=int, default=None, metavar="N", help="seed for the scene layout")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="wall-clock limit in seconds")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.library.commands:cmd_exec")  # the sandbox command, given the library

    # skills
    skills = add("skills", "the skill library")
    skills_sub = skills.add_subparsers(dest="skills_command", metavar="ACTION", required=True)

    def sk(name: str, help_text: str) -> argparse.ArgumentParser:
        sp = skills_sub.add_parser(name, help=help_text, description=help_text)
        _common(sp)
        sp.set_defaults(handler=f"rvlab.library.commands:cmd_skills_{name}")
        return sp

    sp = sk("list", "list stored skills")
    sp.add_argument("--json", action="store_true")
    sp = sk("show", "show a skill's code and metadata")
    sp.add_argument("name", metavar="NAME[@V]", help="a stored skill, optionally one version (default the latest)")
    sp.add_argument("--json", action="store_true")
    sp = sk("search", "semantic search over skill descriptions")
    sp.add_argument("query", metavar="QUERY", help='what the skill should do, in words, e.g. "stack two cubes"')
    sp.add_argument("-k", type=int, default=None, dest="k", metavar="K",
                    help="how many skills to show (default loop.top_k)")
    sp.add_argument("--json", action="store_true")
    sp = sk("add", "verify a skill file in the sandbox and store it")
    sp.add_argument("file", metavar="FILE", help="the skill file to store")
    sp.add_argument("--kwargs", metavar="JSON", default="{}",
                    help="keyword arguments for run() while verifying, as a JSON object (default {})")
    sp.add_argument("--no-verify", action="store_true", help="store after a policy compile check only")
    sp.add_argument("--json", action="store_true")
    sp = sk("rm", "remove a skill (all versions, or NAME@V); it goes to the library's trash")
    sp.add_argument("name", metavar="NAME[@V]", help="the skill to remove, or one version of it")
    sp.add_argument("--force", action="store_true", help="remove it even when other stored skills call it")
    sp = sk("trash", "list the removed skills that `skills restore` can put back")
    sp.add_argument("--json", action="store_true")
    sp = sk("restore", "put a removed skill back from the library's trash (its most recent removal)")
    sp.add_argument("name", metavar="NAME[@V]", help="the removed skill, or one removed version of it")
    sp = sk("deps", "a skill's call tree")
    sp.add_argument("name", metavar="NAME", help="the skill whose calls to show")
    sp.add_argument("--json", action="store_true")
    sp = sk("verify", "re-run each skill's learned task (its checks judge) on its own layout and re-targeted seeds")
    sp.set_defaults(handler="rvlab.tasks.commands:cmd_skills_verify")
    sp.add_argument("name", nargs="?", default=None, metavar="NAME", help="the skill to verify (or --all)")
    sp.add_argument("--all", action="store_true", help="verify every stored skill")
    sp.add_argument("--seeds", type=int, default=0, metavar="N",
                    help="also re-run each learned task on seeded layouts 1..N, re-targeted to each")
    sp.add_argument("--seed", type=int, default=0,
                    help="the seeded layout for skills that kept no learned task (they are judged by run() alone)")
    sp.add_argument("--json", action="store_true")
    sp = sk("export", "write the library to one archive")
    sp.add_argument("archive", metavar="ARCHIVE.tar.gz", help="the archive to write")
    sp = sk("import", "merge skills from an archive")
    sp.add_argument("archive", metavar="ARCHIVE.tar.gz", help="an archive written by `rvlab skills export`")
    sp = sk("reindex", "rebuild the vector index from the skill files")
    sp.add_argument("--json", action="store_true")
    sp = sk("doctor", "find and repair drift between files and index")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--dry-run", action="store_true",
                    help="only say what would be repaired (runs on a copy of the library; nothing changes)")
    sp.add_argument("--from", dest="sources", metavar="PATH", action="append", default=None,
                    help="an export archive (or a directory) to restore damaged skills from; repeatable "
                    "(the home's run directories are always searched)")

    # solve
    p = add("solve", "solve one task given in words: checks from the phrase rules or the LLM, then plan, run "
            "sandboxed, verify and store, like a curriculum task (exit 1 if it fails)")
    _llm_options(p)
    p.add_argument("text", metavar="TEXT", help='the task in words, e.g. "put cube_red in the box"')
    p.add_argument("--name", metavar="NAME", default=None, help="task name (default: from the text)")
    p.add_argument("--checks", metavar="JSON", default=None,
                   help='checks as a JSON list, e.g. \'[{"check": "in_box", "obj": "cube_red"}]\' '
                   "(default: derived from the text)")
    p.add_argument("--no-store", action="store_true", default=argparse.SUPPRESS,
                   help="verify but do not store the skill")
    p.add_argument("--dry-run", action="store_true",
                   help="only show the checks (and sub-goals) the task would run with; plan and run nothing")
    p.add_argument("--json", action="store_true", help="end with one JSON summary on stdout")
    p.set_defaults(handler="rvlab.headless:cmd_solve")

    # eval / report
    # eval's --library replaces the common one (same dest): here it names where each run's library starts
    p = add("eval", "several independent runs from the same starting library, then one report",
            conflict_handler="resolve")
    _llm_options(p)
    p.add_argument("--runs", type=int, default=5, metavar="N", help="independent runs, seeds 0..N-1 (default 5)")
    p.add_argument("--jobs", type=int, default=1, metavar="J",
                   help="with --engine local: runs at a time (default 1)")
    p.add_argument("--engine", choices=list(EVAL_ENGINES), default=None,
                   help="where runs execute: local processes (default; eval.engine) or one Ray task per run "
                        "(needs rvlab[ray])")
    p.add_argument("--address", metavar="ADDR", default=None,
                   help="with --engine ray: the Ray cluster to join, e.g. auto (the one this machine is part of) "
                        "or HEAD:6379 (default eval.ray_address; none: start a local Ray instance)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="the evaluation directory (default HOME/evals/<time>); must not hold one already")
    p.add_argument("--suite", metavar="NAME|FILE", default=None,
                   help="run a task suite (scenes/suites/NAME.toml, or a task file) instead of the curriculum")
    p.add_argument("--library", metavar="DIR|seed", default=argparse.SUPPRESS,
                   help="where each run's library starts: 'seed' (default) = the seed skills only; DIR = a copy "
                        "of that library's skills (DIR itself is never written)")
    p.add_argument("--no-store", action="store_true", default=argparse.SUPPRESS,
                   help="each run verifies skills but stores none, so every task meets the starting library as "
                        "it is (with --library seed: the seed skills only)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.runs.commands:cmd_eval")
    p = add("report", "tables and plots from run directories")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="run directories, or directories holding them (an eval directory)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="where to write report.md and the plots (default RUN_DIR/report, or HOME/reports/<time>)")
    p.add_argument("--compare", nargs="+", metavar="RUN_DIR", default=None,
                   help="a second set of runs to compare (side by side, per task too when both ran a suite)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.runs.commands:cmd_report")

    # config
    p = add("config", "show the config file, what each settings layer (defaults < file < environment < flags) "
            "sets, and the effective settings; flags given here show as the flags layer")
    _llm_options(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler="rvlab.config_show:cmd_config")

    # serve (the lab in a web browser; rvlab[web])
    p = add("serve", "serve the lab to a web browser through textual-serve (one lab per tab; needs rvlab[web])")
    _llm_options(p)
    p.add_argument("--host", default="127.0.0.1", help="the address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="the port to listen on (default 8000)")
    p.set_defaults(handler="rvlab.tui.serve:cmd_serve")

    # completion
    p = add("completion", "print a shell completion script; e.g. bash: source <(rvlab completion bash), "
            "zsh: the same in ~/.zshrc, fish: rvlab completion fish > ~/.config/fish/completions/rvlab.fish")
    p.add_argument("shell", nargs="?", choices=list(SHELLS), help="the shell to complete in")
    p.add_argument("--names", choices=list(NAME_KINDS), default=None,
                   help="print the names of one kind, one a line, instead of a script (what the scripts ask for "
                        "when Tab completes a skill, scene or suite)")
    p.set_defaults(handler="rvlab.completion:cmd_completion", build_parser=build_parser)  # the tree it completes
    _json_anywhere(parser)
    return parser


def _config_error_line(exc: Exception, args: argparse.Namespace) -> str:
    """Name the flag when the bad value came from one (`--tasks: ...`), else the setting and its layer."""
    key, given = getattr(exc, "key", ""), settings_overrides(args)
    for flag, _, dotted in FLAG_SETTINGS:
        if key and dotted == key and given.get(key) is not None:
            return f"{flag}: {getattr(exc, 'detail', '')}"
    return str(exc)


def _resolve(spec: str):
    module_name, func_name = spec.split(":")
    return getattr(importlib.import_module(module_name), func_name)


def main(argv: Sequence[str] | None = None) -> int:
    from rvlab.config import ConfigError, load_settings
    from rvlab.textsafe import terminal_text

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        settings = load_settings(settings_overrides(args))
        if settings.llm.replay:  # a recording replays with the settings it was made with (flags still win)
            from rvlab.agents.llm.replay import apply_recorded_settings

            apply_recorded_settings(settings, settings_overrides(args),
                                    notify=lambda line: print(terminal_text(line), file=sys.stderr))
    except ConfigError as exc:
        parser.exit(2, terminal_text(f"rvlab: error: {_config_error_line(exc, args)}") + "\n")
    handler = getattr(args, "handler", None)
    if handler is None:
        handler = "rvlab.headless:cmd_auto" if args.auto else "rvlab.tui.launch:cmd_lab"
    try:
        return int(_resolve(handler)(args, settings) or 0)
    except UsageError as exc:  # it may quote a task file's or a flag's text
        print(terminal_text(f"rvlab: error: {exc}"), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rvlab: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `rvlab skills list --json | head`
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
