"""Regression: the real qwen2.5-coder:1.5b on the workshop scene (issue 31), recorded and replayed.

- `workshop-ladder`: the ladder's second part (drawer and lid opened and closed, a block pushed, a cube turned,
  then cubes shut in the drawer and the chest and a cube set against the pushed block), from the seed skills,
  storing what verifies; the replay stores the same skills under the same names.

(The held-out workshop suite's runs from this library and from the seed skills are not recorded yet: both were
stopped for time; their partial figures are in the README.)

Only the model's answers are replayed; prompts, validation, the joint/push/turn moves, direct reuse, sandboxed
physics and checks all run for real, so a change to any of them that changes a prompt makes the replay diverge
(a message names the request): re-record then.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from inprocess import run_rvlab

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
