"""Regression: recorded real sessions with qwen2.5-coder:1.5b on the held-out suites replay to the same outcomes,
each task meeting the starting library as it is (`--no-store`): once from the library that model learned on the
ladder (a ladder recording is replayed first to rebuild it: tests/ladder_replay.py), once from the seed skills
only. `offladder` (scenes/suites/offladder.toml, 25 tasks at fixed layouts: 25 verified from the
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
import tomllib
from pathlib import Path

import pytest
from inprocess import run_rvlab
from recording_edit import without_exchanges_for
from ladder_replay import CALLS, PLAN_EVERY_ATTEMPT, PLANNED, ladder_replay

pytestmark = pytest.mark.long  # seven suite replays and the ladder they start from

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
SUITES = Path(__file__).resolve().parents[1] / "scenes" / "suites"
RECORDINGS = {  # (suite, condition) -> the recording's stem in FIXTURES
    ("offladder", "learned"): "suite-learned", ("offladder", "seed"): "suite-seed",
    ("relational", "learned"): "relational-learned", ("relational", "seed"): "relational-seed",
    ("goals", "learned"): "goals-learned", ("goals", "seed"): "goals-seed",
    ("offladder", "direct"): "offladder-direct", ("relational", "direct"): "relational-direct",
    ("goals", "direct"): "goals-direct",
}
"""`learned` and `seed` were recorded planning every attempt (`loop.reuse = plan`), `learned` from the library of
the ladder recorded so (`qwen2.5-coder-1.5b`); `direct` with today's defaults (`loop.reuse = direct`, its
expected file's env says so, and `loop.planner_example = calls`) from the library of the ladder recorded with
them (`ladder-calls`), where a task that learned skills cover asks the model nothing (issue 30)."""
LIBRARY_OF = {"learned": PLANNED, "direct": CALLS}
"""Which ladder recording's library each condition starts from (the seed condition: none)."""


def replay(recording: Path, home: Path, *args: str, env: dict[str, str] | None = None) -> dict:
    """The recording replayed. A session that asked the model nothing (every task done by direct reuse) recorded
    no exchange, and a replay needs one: it runs on the labelled stand-in then, and the caller's comparison of
    tokens (0 recorded) fails if any task asked it anything."""
    asked = len(recording.read_text(encoding="utf-8").splitlines()) > 1
    backend = ["--llm", "replay", "--replay", str(recording)] if asked else ["--llm", "scripted"]
    code, out, err = run_rvlab([*backend, "--model", "qwen2.5-coder:1.5b", "--json", "--home", str(home), *args],
                               PLAN_EVERY_ATTEMPT | (env or {}))
    assert code in (0, 1), err[-3000:]
    return json.loads(out)


def outcomes(summary: dict) -> list[tuple]:
    return [(t["name"], t["success"], t["attempts"], t["checks_passed"]) for t in summary["tasks"]]


@pytest.fixture(scope="module")
def ladder_library(tmp_path_factory):
    """`library(condition)`: the library the 1.5B model learned on the ladder recording the condition starts from,
    rebuilt by replaying it (once a session, shared with test_replay_small_model and test_replay_ladder_calls:
    tests/ladder_replay.py); copied before use, never written."""
    def library(condition: str) -> Path:
        replayed = ladder_replay(tmp_path_factory, LIBRARY_OF[condition])
        assert replayed.code in (0, 1), replayed.err[-3000:]
        return replayed.library

    return library


@pytest.mark.timeout(900)  # the first one also rebuilds the ladder library (a nine-task replay)
@pytest.mark.parametrize("suite, condition", list(RECORDINGS))
def test_recorded_suite_runs_replay_to_the_same_outcomes(suite, condition, ladder_library, tmp_path):
    stem = RECORDINGS[(suite, condition)]
    expected = json.loads((FIXTURES / f"{stem}.expected.json").read_text())
    home = tmp_path / "home"
    if condition in ("learned", "direct"):
        from rvlab.runs.evaluate import copy_library

        copy_library(ladder_library(condition), home / "library")
    before = skill_names(home / "library")
    summary = replay(FIXTURES / f"{stem}.jsonl", home, "--auto", "--task-file", str(SUITES / f"{suite}.toml"),
                     "--tasks", str(len(expected["outcomes"])), *expected.get("args", []), env=expected["env"])
    assert summary["backend"] == ("replay" if expected["tokens_total"] else "scripted")
    assert outcomes(summary) == [tuple(t) for t in expected["outcomes"]]
    assert summary["tokens_total"] == expected["tokens_total"]
    reused = {t["name"]: t["reused"] for t in summary["tasks"] if t.get("reused")}
    assert reused == expected.get("reused", {})  # done by direct reuse, and by which skill
    assert all(t["llm_calls"] == 0 for t in summary["tasks"] if t["name"] in reused and t["attempts"] == 1)
    if "--no-store" in expected.get("args", []):  # each task met the starting library as it was
        from rvlab.sandbox.sources import seed_skills_dir

        seeds = {p.stem for p in seed_skills_dir().glob("*.py")}
        assert skill_names(home / "library") - before <= seeds  # nothing learned was added
        assert all(t["same_as"] == t["skill"] for t in summary["tasks"] if t.get("skill"))  # an existing skill


def skill_names(library: Path) -> set[str]:
    return {p.name for p in (library / "skills").iterdir()} if (library / "skills").is_dir() else set()


def phrase_rule_tasks(task_file: str, scene: str = "tabletop") -> dict[str, str]:
    """The recorded phrasings the phrase rules answer now, name -> description: no LLM is asked for them (a
    list of objects, e.g. the tower of all four cubes, is a rule's since the model was recorded). Prepared as
    the dry run prepares them, on the layout it starts from (in physics): a rule's goal that validation refuses there (a
    between whose spot a kept object holds) goes to the model as recorded."""
    from rvlab.sim.world import World
    from rvlab.tasks.given import prepare
    from rvlab.tasks.taskfile import TaskSpec

    world = World(scene, seed=None)
    obs = world.observation()
    world.close()
    tasks = tomllib.loads(task_file)["tasks"]
    return {t["name"]: t["description"] for t in tasks
            if prepare(TaskSpec(name=t["name"], description=t["description"]), obs).checks_origin == "phrase_rules"}


def test_recorded_check_derivation_replays_to_the_same_checks(tmp_path):
    expected = json.loads((FIXTURES / "phrasings.expected.json").read_text())
    tasks = tmp_path / "phrasings.toml"
    tasks.write_text(expected["task_file"])
    handled = phrase_rule_tasks(expected["task_file"])
    assert set(handled) == {"p01", "p02", "p03"}  # a tower of all four cubes; two cubes into the box; a swap
    recording = without_exchanges_for(FIXTURES / "phrasings.jsonl", list(handled.values()), tmp_path / "asked.jsonl")
    code, out, err = run_rvlab(["--auto", "--task-file", str(tasks), "--dry-run", "--llm", "replay", "--replay",
                                str(recording), "--model", "qwen2.5-coder:1.5b", "--json",
                                "--home", str(tmp_path / "home")])
    assert code in (0, 1), err[-3000:]
    got = {t["name"]: (t["checks_origin"], t["checks"]) for t in json.loads(out)["tasks"]}
    assert {name for name, (origin, _) in got.items() if origin == "phrase_rules"} == set(handled)
    assert {n: v for n, v in got.items() if n not in handled} == {
        name: (origin, checks) for name, (origin, checks) in expected["derived"].items() if name not in handled}
