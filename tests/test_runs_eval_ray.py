"""`rvlab eval --engine ray` on a local Ray instance started here (the machine's two CPUs), scripted backend:
the same evaluation directory and report as the local engine for the same seeds, also when a Ray worker
is killed in the middle of a run (the run is retried from nothing). The local engine's evaluation is the one
tests/test_runs_eval.py asserts on, made once per session (tests/local_eval.py)."""

from __future__ import annotations

import json
import os
import re
import signal
import threading
import time
from pathlib import Path

import pytest
from local_eval import RUNS, TASKS, local_eval

ray = pytest.importorskip("ray")

from rvlab.cli import main  # noqa: E402


@pytest.fixture(scope="module")
def ray_instance():
    """A local Ray instance whose workers run at the tests' own priority. Ray starts its workers at nice 15
    (RAY_worker_niceness), so the runs' children, started by a worker, got almost no CPU while the other test
    process of `-n 2` was busy: the test took 36 s on an idle machine, 213 s at load 12, and passed or hit
    the 240 s timeout by what the other process happened to run."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("RAY_worker_niceness", "0")  # read by the raylet ray.init starts
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture
def clean_env(monkeypatch):
    """The defaults, as the shared local evaluation runs with (tests/inprocess.without_rvlab_settings)."""
    for name in [n for n in os.environ if n.startswith("RVLAB_")]:
        monkeypatch.delenv(name)
    monkeypatch.setenv("RVLAB_CONFIG", os.devnull)


def _eval(tmp_path: Path, capsys, name: str, *extra: str) -> tuple[int, dict, str]:
    out = tmp_path / name
    code = main(["--home", str(tmp_path / "home"), "eval", "--runs", str(RUNS), "--tasks", str(TASKS), "--llm",
                 "scripted", "--out", str(out), "--json", *extra])
    captured = capsys.readouterr()
    return code, json.loads(captured.out), captured.err


def _files(out: Path) -> list[str]:
    """Every file of an evaluation directory, run ids (a time stamp) replaced."""
    return sorted(re.sub(r"runs/[0-9a-f-]+/", "runs/ID/", str(p.relative_to(out)))
                  for p in out.rglob("*") if p.is_file())


def _per_run(data: dict) -> list[tuple]:
    """What each run did: seed, exit status, and each task's name, success and attempts; skills stored."""
    runs = sorted(data["sets"][0]["runs"], key=lambda r: r["seed"])
    return [(r["seed"], r["tasks_completed"], r["tokens_total"], r["llm_calls"],
             [(s["name"], s["version"], s["origin"]) for s in r["skills"]]) for r in runs]


def _kill_first_worker_of_run_1(out: Path, killed: list[int], stop: threading.Event) -> None:
    """Wait for run 1's child, then SIGKILL its parent: the Ray worker running the task (once)."""
    marker = f"--home\0{out / 'run-1'}\0"
    while not stop.is_set():
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit():
                continue
            try:
                cmdline = (proc / "cmdline").read_bytes().decode(errors="replace")
                if marker not in cmdline:
                    continue
                parent = int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
                parent_cmd = (Path("/proc") / str(parent) / "cmdline").read_bytes().decode(errors="replace")
            except (OSError, ValueError, IndexError):
                continue
            if "ray" in parent_cmd and (out / "run-1" / "stderr.log").exists():
                time.sleep(1.0)  # let the child get going: the retry must cope with a half-written home
                os.kill(parent, signal.SIGKILL)
                killed.append(parent)
                return
        time.sleep(0.2)


@pytest.mark.long  # a local Ray instance, two evaluations and a killed worker
@pytest.mark.timeout(600)  # six rvlab children and a Ray instance: minutes on a loaded machine, as the replays
def test_ray_engine_matches_the_local_engine_and_retries_a_killed_worker(tmp_path, tmp_path_factory, capsys,
                                                                          ray_instance, clean_env):
    made = local_eval(tmp_path_factory)  # --jobs RUNS: both runs at once, as the Ray instance's two CPUs run them
    assert made.code == 0, made.err[-3000:]
    local, local_out = made.data, made.out_dir

    killed: list[int] = []
    stop = threading.Event()
    watcher = threading.Thread(target=_kill_first_worker_of_run_1, args=(tmp_path / "ray", killed, stop),
                               daemon=True)
    watcher.start()
    try:
        code, remote, err = _eval(tmp_path, capsys, "ray", "--engine", "ray")
    finally:
        stop.set()
        watcher.join(timeout=5)
    assert code == 0, err[-3000:]
    assert killed, "the test did not manage to kill run 1's Ray worker"
    assert "submitted to a local Ray instance" in err and f"eval: run {RUNS}/{RUNS} finished" in err
    assert f"eval: {RUNS} of {RUNS} runs done" in err  # the status line's count

    # the same outcomes run by run, the same report figures, the same files
    assert [(r["index"], r["seed"], r["exit_code"]) for r in remote["eval"]["runs"]] == \
        [(r["index"], r["seed"], r["exit_code"]) for r in local["eval"]["runs"]] == [(1, 0, 0), (2, 1, 0)]
    assert _per_run(remote) == _per_run(local)
    for key in ("runs", "tasks_attempted", "tasks_completed", "success_rate", "first_attempt_rate",
                "tokens_total", "llm_calls", "reuse"):
        assert remote["sets"][0]["aggregate"][key] == local["sets"][0]["aggregate"][key], key
    assert _files(tmp_path / "ray") == _files(local_out)
    for run in remote["eval"]["runs"]:  # one run directory each: the killed attempt left nothing behind
        home = tmp_path / "ray" / f"run-{run['index']}"
        assert len(run["run_dirs"]) == 1 and run["run_dirs"][0].startswith(str(home))

    plan_local = json.loads((local_out / "eval.json").read_text())
    plan_ray = json.loads((tmp_path / "ray" / "eval.json").read_text())
    assert (plan_local["engine"], plan_ray["engine"]) == ("local", "ray")
    assert [[a.replace(str(tmp_path / "ray"), str(local_out)) for a in c] for c in plan_ray["commands"]] == \
        plan_local["commands"]


def test_an_address_needs_the_ray_engine(tmp_path, capsys, clean_env):
    assert main(["eval", "--runs", "1", "--llm", "scripted", "--address", "auto", "--out", str(tmp_path / "a")]) == 2
    assert "--address names a Ray cluster: it needs --engine ray" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
