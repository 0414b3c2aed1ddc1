"""`rvlab --auto` headless: the nine-task ladder with the scripted stand-in, JSON summary, exit codes."""

import json
import subprocess
import sys


def _auto(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "rvlab", "--auto", "--llm", "scripted", "--home", str(tmp_path),
                           *args], capture_output=True, text=True, timeout=300)


def test_nine_task_ladder_with_scripted_backend(tmp_path):
    out = _auto(tmp_path, "--tasks", "9", "--json", "--min-success", "0.85")
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    assert summary["backend"] == "scripted"
    assert len(summary["tasks"]) == 9
    assert sum(t["success"] for t in summary["tasks"]) >= 8
    for task in summary["tasks"]:
        for key in ("name", "success", "attempts", "llm_calls", "prompt_tokens", "completion_tokens",
                    "llm_latency_s", "exec_wall_s", "exec_sim_s", "checks_passed", "critic_success", "skill"):
            assert key in task
    assert summary["tokens_total"] == sum(t["prompt_tokens"] + t["completion_tokens"] for t in summary["tasks"])
    assert "backend scripted" in out.stderr and "stored skill" in out.stderr  # progress and table on stderr
    # the library kept the learned skills, composed from the seed
    listing = subprocess.run([sys.executable, "-m", "rvlab", "--home", str(tmp_path), "skills", "list", "--json"],
                             capture_output=True, text=True, check=True)
    names = {s["name"] for s in json.loads(listing.stdout)["skills"]}
    assert {"pick_and_place_cube", "stack_cubes"} <= names
    run_dirs = list((tmp_path / "runs").iterdir())
    assert len(run_dirs) == 1 and (run_dirs[0] / "events.jsonl").stat().st_size > 0


def test_min_success_sets_exit_status(tmp_path):
    out = _auto(tmp_path, "--tasks", "1", "--retries", "1", "--min-success", "0.5")
    # with one attempt, the scripted backend's first try succeeds: the rate is 1.0, exit 0
    assert out.returncode == 0, out.stderr[-2000:]
    assert "success 100%" in out.stdout
    env_fault = {"RVLAB_LLM__SCRIPTED_FAULTS": "bug_first"}
    import os
    out = subprocess.run([sys.executable, "-m", "rvlab", "--auto", "--llm", "scripted", "--home", str(tmp_path),
                          "--tasks", "1", "--retries", "1", "--min-success", "0.5"], capture_output=True, text=True,
                         timeout=300, env={**os.environ, **env_fault})
    assert out.returncode == 1
    assert "below --min-success" in out.stderr
