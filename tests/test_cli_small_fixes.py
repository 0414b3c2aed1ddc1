"""Smaller items of issue 16: `exec` names an unnamed skill by its file and does not claim a restore after a
compile error; the `--auto --json` summary names the run directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path


def rvlab(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("RVLAB_")} | {"RVLAB_CONFIG": os.devnull}
    return subprocess.run([sys.executable, "-m", "rvlab", "--home", str(tmp_path / "home"), *args],
                          capture_output=True, text=True, timeout=300, env=env)


def test_exec_names_an_unnamed_skill_by_its_file(tmp_path: Path) -> None:
    skill = tmp_path / "wave_hello.py"
    skill.write_text("def run(robot):\n    return True\n")
    out = rvlab(tmp_path, "exec", str(skill))
    assert out.returncode == 0, out.stderr
    assert "skill 'wave_hello' ok" in out.stdout and "'skill'" not in out.stdout


def test_exec_after_a_compile_error_says_nothing_ran(tmp_path: Path) -> None:
    skill = tmp_path / "typo.py"
    skill.write_text("def run(robot):\n    retur True\n")
    out = rvlab(tmp_path, "exec", str(skill))
    assert out.returncode == 1
    assert "compile_error" in out.stdout and "line 2" in out.stdout
    assert "restored" not in out.stdout and "nothing ran" in out.stdout


def test_auto_json_summary_has_the_run_directory(tmp_path: Path) -> None:
    out = rvlab(tmp_path, "--auto", "--llm", "scripted", "--tasks", "1", "--json")
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    run_dir = Path(summary["run_dir"])
    assert run_dir.parent == tmp_path / "home" / "runs" and run_dir.name == summary["run_id"]
    assert (run_dir / "events.jsonl").is_file()
