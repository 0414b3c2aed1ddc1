"""Regression: recorded real sessions with qwen2.5-coder:1.5b on the held-out suites replay to the same outcomes,
each task meeting the starting library as it is (`--no-store`): once from the library that model learned on the
ladder (the ladder recording of tests/test_replay_small_model.py is replayed first to rebuild it), once from the
seed skills only. `offladder` (scenes/suites/offladder.toml, 25 tasks at fixed layouts: 25 verified from the
ladder-learned library, 25 from the seed skills) and `relational` (19 tasks worded by relation on randomised
layouts) and `goals` (16 goals stated without spots; figures in the expected files). And the recorded derivation of checks from ten free-text phrasings
(`--dry-run`) replays to the same checks.

Only the model's answers are replayed; prompt building, parsing, validation, sub-goals, sandboxed execution,
checks and the verdict policy run for real. A change to a prompt template, an example, the suite or the seed
skills makes a replay diverge with a message naming the request: re-record then (commands in each expected
file's "command").
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
SUITES = Path(__file__).resolve().parents[1] / "scenes" / "suites"
RECORDINGS = {  # (suite, condition) -> the recording's stem in FIXTURES
    ("offladder", "learned"): "suite-learned", ("offladder", "seed"): "suite-seed",
    ("relational", "learned"): "relational-learned", ("relational", "seed"): "relational-seed",
    ("goals", "learned"): "goals-learned", ("goals", "seed"): "goals-seed",
}


def replay(recording: Path, home: Path, *args: str, env: dict[str, str] | None = None) -> dict:
    out = subprocess.run([sys.executable, "-m", "rvlab", "--llm", "replay", "--replay", str(recording),
                          "--model", "qwen2.5-coder:1.5b", "--json", "--home", str(home), *args],
                         capture_output=True, text=True, timeout=900, env={**os.environ, **(env or {})})
    assert out.returncode in (0, 1), out.stderr[-3000:]
    return json.loads(out.stdout)


def outcomes(summary: dict) -> list[tuple]:
    return [(t["name"], t["success"], t["attempts"], t["checks_passed"]) for t in summary["tasks"]]


@pytest.fixture(scope="module")
def ladder_library(tmp_path_factory) -> Path:
    """The library the 1.5B model learned on the ladder, rebuilt by replaying its recording."""
    expected = json.loads((FIXTURES / "qwen2.5-coder-1.5b.expected.json").read_text())
    home = tmp_path_factory.mktemp("ladder")
    replay(FIXTURES / "qwen2.5-coder-1.5b.jsonl", home, "--auto", "--tasks", str(len(expected["tasks"])),
           env=expected["env"])
    return home / "library"


@pytest.mark.timeout(900)  # the first one also rebuilds the ladder library (a nine-task replay)
@pytest.mark.parametrize("suite, condition", list(RECORDINGS))
def test_recorded_suite_runs_replay_to_the_same_outcomes(suite, condition, ladder_library, tmp_path):
    stem = RECORDINGS[(suite, condition)]
    expected = json.loads((FIXTURES / f"{stem}.expected.json").read_text())
    home = tmp_path / "home"
    if condition == "learned":
        from rvlab.runs.evaluate import copy_library

        copy_library(ladder_library, home / "library")
    before = skill_names(home / "library")
    summary = replay(FIXTURES / f"{stem}.jsonl", home, "--auto", "--task-file", str(SUITES / f"{suite}.toml"),
                     "--tasks", str(len(expected["outcomes"])), *expected.get("args", []), env=expected["env"])
    assert summary["backend"] == "replay"
    assert outcomes(summary) == [tuple(t) for t in expected["outcomes"]]
    assert summary["tokens_total"] == expected["tokens_total"]
    if "--no-store" in expected.get("args", []):  # each task met the starting library as it was
        from rvlab.sandbox.sources import seed_skills_dir

        seeds = {p.stem for p in seed_skills_dir().glob("*.py")}
        assert skill_names(home / "library") - before <= seeds  # nothing learned was added
        assert all(t["same_as"] == t["skill"] for t in summary["tasks"] if t.get("skill"))  # an existing skill


def skill_names(library: Path) -> set[str]:
    return {p.name for p in (library / "skills").iterdir()} if (library / "skills").is_dir() else set()


def test_recorded_check_derivation_replays_to_the_same_checks(tmp_path):
    expected = json.loads((FIXTURES / "phrasings.expected.json").read_text())
    tasks = tmp_path / "phrasings.toml"
    tasks.write_text(expected["task_file"])
    out = subprocess.run([sys.executable, "-m", "rvlab", "--auto", "--task-file", str(tasks), "--dry-run",
                          "--llm", "replay", "--replay", str(FIXTURES / "phrasings.jsonl"), "--model",
                          "qwen2.5-coder:1.5b", "--json", "--home", str(tmp_path / "home")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode in (0, 1), out.stderr[-3000:]
    got = {t["name"]: (t["checks_origin"], t["checks"]) for t in json.loads(out.stdout)["tasks"]}
    assert got == {name: (origin, checks) for name, (origin, checks) in expected["derived"].items()}
