"""`rvlab --auto` headless: the nine-task ladder with the scripted stand-in, JSON summary, exit codes.

What these cost is CPU, so on a loaded machine (the suite beside other work) their time grows with the load. As
subprocesses each paid for a fresh interpreter importing torch and loading the embedding model: the ladder took
~13 s of CPU, half of it that, and under load came to 237 s of its 240 s budget; a one-task run cost nearly as
much. So they run in this process (the `rvlab` fixture, as tests/test_library_composition.py runs the
ladder) with the session's embedding model, loaded in the first test below (which checks what the ladder's
reuse starts from); the ladder itself is then ~6 s of CPU. The real process's exit status and its stdout
carrying exactly one JSON document are checked on the session's local evaluation's runs (real `rvlab --auto
--json` children, tests/local_eval.py) at the end of this file, with SIGINT on a child of its own, and by
tests/test_runs_resume.py.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from inprocess import completed, without_rvlab_settings
from local_eval import local_eval

FIRST_TASK = "Pick up cube_red and place it on the table at [0.500, 0.100]."  # the scripted ladder's first rung


# Loading torch and the embedding model (the `embedder` fixture, once per test session) is ~5 s of CPU and no
# waiting; with two busy processes beside the suite it took 188 s, and this test's index build 41 s more.
@pytest.mark.timeout(480)  # twice that: CPU work, not a wait that could hang
def test_the_seed_library_finds_the_first_rungs_skill_by_meaning(tmp_path, embedder):
    # the embedding model, offline, on the seed skills a new home starts with (the ladder composes from these)
    from rvlab.library.store import SkillLibrary, default_seed_dir

    library = SkillLibrary(tmp_path / "library", seed_dir=default_seed_dir(), embedder=embedder)
    try:
        hits = library.search(FIRST_TASK, k=3)
    finally:
        library.close()
    assert hits and hits[0].name == "pick_and_place_cube", hits


def test_nine_task_ladder_with_scripted_backend(tmp_path, rvlab, embedder):
    code, out, err = rvlab(tmp_path, "--auto", "--llm", "scripted", "--tasks", "9", "--json", "--min-success", "0.85")
    assert code == 0, err[-2000:]
    summary = json.loads(out)
    assert summary["backend"] == "scripted"
    assert len(summary["tasks"]) == 9
    assert sum(t["success"] for t in summary["tasks"]) >= 8
    for task in summary["tasks"]:
        for key in ("name", "success", "attempts", "llm_calls", "prompt_tokens", "completion_tokens",
                    "llm_latency_s", "exec_wall_s", "exec_sim_s", "checks_passed", "critic_success", "skill"):
            assert key in task
    assert summary["tokens_total"] == sum(t["prompt_tokens"] + t["completion_tokens"] for t in summary["tasks"])
    assert "backend scripted" in err and "stored skill" in err  # progress and table on stderr
    # the library kept the learned skills, composed from the seed
    code, listing, err = rvlab(tmp_path, "skills", "list", "--json")
    assert code == 0, err
    names = {s["name"] for s in json.loads(listing)["skills"]}
    assert {"pick_and_place_cube", "stack_cubes"} <= names
    run_dirs = list((tmp_path / "runs").iterdir())
    assert len(run_dirs) == 1 and (run_dirs[0] / "events.jsonl").stat().st_size > 0


def test_min_success_sets_exit_status(tmp_path, rvlab, embedder, monkeypatch):
    # main()'s return value is the process's exit status (`raise SystemExit(main())`, and the console script)
    code, out, err = rvlab(tmp_path, "--auto", "--llm", "scripted", "--tasks", "1", "--retries", "1",
                           "--min-success", "0.5")
    # with one attempt, the scripted backend's first try succeeds: the rate is 1.0, exit 0
    assert code == 0, err[-2000:]
    assert "success 100%" in out
    monkeypatch.setenv("RVLAB_LLM__SCRIPTED_FAULTS", "bug_first")
    monkeypatch.setenv("RVLAB_LOOP__REUSE", "plan")  # the planner's bug must run, not the first run's skill reused
    code, out, err = rvlab(tmp_path, "--auto", "--llm", "scripted", "--tasks", "1", "--retries", "1",
                           "--min-success", "0.5")
    assert code == 1, err[-2000:]
    assert "below --min-success" in err


HOSTILE = "\x1b[2J\x1b]0;PWNED\x07"  # clears the screen and sets the terminal's title when printed raw
RAW_CONTROLS = ("\x1b", "\x07", "\x00", "\x9b")


def _has_raw_control(text: str) -> bool:
    return any(c in text for c in RAW_CONTROLS)


def test_progress_lines_escape_what_skills_and_models_wrote():
    # a skill that prints or raises escape sequences, a proposal whose description holds them: the progress
    # on stderr shows them as visible escapes
    import io

    from rvlab import events as ev
    from rvlab.headless import Progress

    out = io.StringIO()
    say = Progress(out)
    say(ev.ProposalReady(task_id=0, attempt=0, proposal={"name": "t", "difficulty": 1,
                                                         "description": f"put it\x00 {HOSTILE}"}))
    say(ev.ExecutionFinished(task_id=0, attempt=1, result={
        "ended": "raised", "wall_time_s": 0.1, "sim_time_s": 0.2,
        "error": {"type": "RuntimeError", "message": HOSTILE}}))
    say(ev.Notice(task_id=0, attempt=1, level="warning", text=HOSTILE))
    text = out.getvalue()
    assert not _has_raw_control(text) and text.count("\n") == 3
    assert text.count("\\x1b") == 6


def test_a_hostile_task_text_reaches_no_terminal_raw(tmp_path, rvlab, embedder):
    # `rvlab solve` and a task file with ESC, BEL and NUL in the description: progress, table and the
    # JSON summary carry none of them raw (JSON writes them as \u escapes). The checks are given, so the task
    # verifies and every output of a finished task is exercised (a phrase rule reads a request whole, and
    # these words with control characters after them are no phrasing it knows)
    checks = json.dumps([{"check": "in_box", "obj": "cube_red"}])
    code, out, err = rvlab(tmp_path, "solve", f"put cube_red in the box {HOSTILE}", "--checks", checks, "--llm",
                           "scripted", "--no-store")
    assert code == 0, err[-2000:]
    assert not _has_raw_control(out + err) and "\\x1b]0;PWNED\\x07" in err
    task_file = tmp_path / "tasks.toml"
    task_file.write_text('[[tasks]]\nname = "box_red"\ndescription = "put cube_red in the box '
                         '\\u001b[2J\\u0007\\u0000"\nchecks = [{check = "in_box", obj = "cube_red"}]\n',
                         encoding="utf-8")
    code, out, err = rvlab(tmp_path, "--auto", "--llm", "scripted", "--task-file", str(task_file), "--json",
                           "--no-store")
    assert code == 0, err[-2000:]
    assert not _has_raw_control(out + err)
    assert json.loads(out)["tasks"][0]["name"] == "box_red"


@pytest.mark.timeout(600)  # two rvlab children, or waiting for another test process to finish making them
def test_the_real_process_prints_one_json_summary_naming_its_run_directory(tmp_path_factory):
    """`rvlab --auto --llm scripted --tasks 1 --json --home HOME` as real processes: the runs of the session's
    local evaluation are exactly that (tests/local_eval.py; the engine keeps each child's stdout as written, in
    HOME/stdout.json), so no child of its own is started for this (another torch import and model load)."""
    made = local_eval(tmp_path_factory)
    assert made.code == 0, made.err[-3000:]
    for run in made.data["eval"]["runs"]:
        home = made.out_dir / f"run-{run['index']}"
        assert run["exit_code"] == 0
        summary = json.loads((home / "stdout.json").read_text(encoding="utf-8"))  # one JSON document, nothing else
        run_dir = Path(summary["run_dir"])
        assert run_dir.parent == home / "runs" and run_dir.name == summary["run_id"]
        assert (run_dir / "events.jsonl").is_file()


def _as_from_a_terminal() -> None:
    """The child starts with Ctrl-C as a shell gives it: SIGINT neither ignored nor blocked. Both are inherited
    through exec, and under `pytest -n 2` the worker running this file has, after some earlier file (not yet
    found), left SIGINT so that the child ran all its tasks through the signal and exited 0 (CI, twice)."""
    import signal

    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_exits_130_and_prints_the_command_that_resumes_the_run(tmp_path):
    import shlex
    import signal
    import time

    env = {k: v for k, v in os.environ.items() if not k.startswith("RVLAB_")} | {"RVLAB_CONFIG": os.devnull}
    home = ["--home", str(tmp_path / "home")]
    proc = subprocess.Popen([sys.executable, "-m", "rvlab", *home, "--auto", "--llm", "scripted", "--tasks", "3"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_as_from_a_terminal)
    lines = []
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:  # interrupt once the first task is under way
        line = proc.stderr.readline()
        lines.append(line)
        if "[task 1]" in line or not line:
            break
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()  # through the same buffer as readline: communicate() would skip what it holds
    proc.wait(timeout=120)
    assert proc.returncode == 130, "".join(lines) + rest
    resume = [line for line in rest.splitlines() if "rvlab --auto --resume " in line]
    assert len(resume) == 1, rest
    command = shlex.split(resume[0].split("to go on: ", 1)[1])
    assert command[:3] == ["rvlab", "--auto", "--resume"] and Path(command[3]).parent == tmp_path / "home" / "runs"
    # as printed (no --home): the run directory carries its settings. Run in this process (a second child would
    # import torch and load the embedding model again, ~12 s of CPU): what is tested is the printed command
    again = completed([*command[1:], "--tasks", "1", "--json"], without_rvlab_settings())
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.loads(again.stdout)["run_dir"] == command[3]  # the same run, continued


def test_a_run_warns_once_per_damaged_skill_before_its_first_task(tmp_path, rvlab, embedder):
    code, _, err = rvlab(tmp_path, "skills", "list")  # a new home: the seed skills
    assert code == 0, err
    code_file = tmp_path / "library" / "skills" / "approach_object" / "v1.py"
    code_file.write_text(code_file.read_text()[:40])  # truncated: no longer what was stored
    code, out, err = rvlab(tmp_path, "--auto", "--llm", "scripted", "--tasks", "1", "--no-store")
    assert code == 0, err[-2000:]
    warnings = [line for line in err.splitlines() if line.startswith("rvlab: warning: approach_object@1")]
    assert len(warnings) == 1 and "rvlab skills doctor" in warnings[0]
    assert err.index(warnings[0]) < err.index("run directory:")  # said before the first task


def test_progress_names_the_scripted_stand_in_once():
    from rvlab import events as ev
    from rvlab.headless import Progress

    line = Progress.describe(ev.LLMCalled(0, 1, role="planner", backend="scripted", model="scripted",
                                          prompt_tokens=10, completion_tokens=2, latency_s=0.0))
    assert line.endswith("(scripted)")
