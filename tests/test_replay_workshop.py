"""Regression: the real qwen2.5-coder:1.5b on the workshop scene (issue 31), recorded and replayed.

- `workshop-ladder`: the ladder's second part (drawer and lid opened and closed, a block pushed, a cube turned,
  then cubes shut in the drawer and the chest and a cube set against the pushed block), from the seed skills,
  storing what verifies; the replay stores the same skills under the same names.

- `workshop-learned` / `workshop-seed`: the held-out workshop suite (scenes/suites/workshop.toml, 16 tasks,
  `--no-store`), once from the library the ladder replay stores, once from the seed skills only; each replays to
  the same outcomes, direct reuse included, and adds no skill to its library. A task that direct reuse does
  since the recording (`direct_since_recorded` in the expected file, with why) asks the model nothing: its
  exchanges are left out of the replay and it must be done by the named skill.

Only the model's answers are replayed; prompts, validation, the joint/push/turn moves, direct reuse, sandboxed
physics and checks all run for real, so a change to any of them that changes a prompt makes the replay diverge
(a message names the request): re-record then.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from inprocess import run_rvlab
from recording_edit import tokens_of_exchanges_for, without_exchanges_for

pytestmark = pytest.mark.long

FIXTURES = Path(__file__).parent / "fixtures" / "replay"


def _expected(stem: str) -> dict:
    return json.loads((FIXTURES / f"{stem}.expected.json").read_text(encoding="utf-8"))


def _replay(stem: str, home: Path, *args: str) -> dict:
    expected = _expected(stem)
    code, out, err = run_rvlab(["--auto", "--llm", "replay", "--replay", str(FIXTURES / f"{stem}.jsonl"), "--model",
                                "qwen2.5-coder:1.5b", "--tasks", str(len(expected["outcomes"])), "--json", "--home",
                                str(home), *expected.get("args", []), *args], expected["env"])
    assert code in (0, 1), err[-3000:]
    summary = json.loads(out)
    assert summary["backend"] == "replay"
    return summary


def outcomes(summary: dict) -> list[list]:
    return [[t["name"], t["success"], t["attempts"], t["checks_passed"], t.get("reused") or ""]
            for t in summary["tasks"]]


@pytest.fixture(scope="module")
def ladder(tmp_path_factory) -> tuple[dict, Path]:
    home = tmp_path_factory.mktemp("workshop-ladder") / "home"
    return _replay("workshop-ladder", home), home


def test_the_workshop_ladder_replays_to_the_same_outcomes_and_stores_the_same_skills(ladder):
    summary, home = ladder
    expected = _expected("workshop-ladder")
    assert outcomes(summary) == expected["outcomes"]
    assert sorted(p.name for p in (home / "library" / "skills").iterdir()) == expected["library"]
    assert summary["tokens_total"] == expected["tokens_total"]


SUITE = Path(__file__).resolve().parents[1] / "scenes" / "suites" / "workshop.toml"


def _direct_since_recorded(expected: dict) -> dict[str, str]:
    """Task name -> the skill@version that does it with no model call since the recording (`direct_since_recorded`
    in the expected file, with why): its exchanges are left out of the replay, the rest replays as recorded."""
    return dict(expected.get("direct_since_recorded", {}).get("tasks", {}))


def _replay_stopped_then_resumed(stem: str, home: Path, work: Path) -> tuple[dict, int]:
    """The suite run as it happened: the first recording replays up to the error that stopped it (the server's
    context was full: two runs shared it), then `--resume` of that run directory replays the rest from the
    resumed recording (`<stem>.resumed-1.jsonl`, where a resume records: runs.resume.continued_recording). Also
    the tokens of the exchanges left out for tasks done directly since the recording."""
    expected = _expected(stem)
    import tomllib

    described = {t["name"]: t["description"] for t in tomllib.loads(SUITE.read_text(encoding="utf-8"))["tasks"]}
    direct = [described[name] for name in _direct_since_recorded(expected)]
    recorded = [FIXTURES / f"{stem}.jsonl", FIXTURES / f"{stem}.resumed-1.jsonl"]
    first, resumed = (without_exchanges_for(r, direct, work / r.name) for r in recorded)
    left_out = sum(tokens_of_exchanges_for(r, direct) for r in recorded)
    code, out, err = run_rvlab(["--auto", "--llm", "replay", "--replay", str(first), "--model",
                                "qwen2.5-coder:1.5b", "--task-file", str(SUITE), "--tasks", str(len(expected["outcomes"])),
                                "--json", "--home", str(home), *expected.get("args", [])], expected["env"])
    stopped = json.loads(out)
    assert code != 0 and len(stopped["tasks"]) == expected["stopped_after"], err[-3000:]
    (run_dir,) = (home / "runs").iterdir()
    code, out, err = run_rvlab(["--auto", "--resume", str(run_dir), "--llm", "replay", "--replay",
                                str(resumed), "--json", "--home", str(home)], expected["env"])
    assert code in (0, 1), err[-3000:]
    return json.loads(out), left_out


@pytest.mark.timeout(900)
@pytest.mark.parametrize("condition", ["learned", "seed"])
def test_the_held_out_workshop_suite_replays_to_the_same_outcomes_from_each_library(condition, ladder, tmp_path):
    stem = f"workshop-{condition}"
    expected = _expected(stem)
    home = tmp_path / "home"
    if condition == "learned":
        from rvlab.runs.evaluate import copy_library

        copy_library(ladder[1] / "library", home / "library")
    before = _skills(home / "library")
    summary, left_out = _replay_stopped_then_resumed(stem, home, tmp_path)
    direct = _direct_since_recorded(expected)
    assert outcomes(summary) == [[name, *rest[:-1], direct.get(name, rest[-1])] for name, *rest in expected["outcomes"]]
    assert all(t["llm_calls"] == 0 for t in summary["tasks"] if t["name"] in direct)
    assert summary["tokens_total"] == expected["tokens_total"] - left_out
    from rvlab.sandbox.sources import seed_skills_dir

    seeds = {p.stem for p in seed_skills_dir().glob("*.py")}
    assert _skills(home / "library") - before <= seeds  # --no-store: nothing learned was added


def _skills(library: Path) -> set[str]:
    return {p.name for p in (library / "skills").iterdir()} if (library / "skills").is_dir() else set()
