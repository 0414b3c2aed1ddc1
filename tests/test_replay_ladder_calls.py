"""Regression: the tabletop ladder with the real qwen2.5-coder:1.5b under today's defaults (issue 30), recorded
and replayed: `loop.reuse = direct` (a rung the learned library already does runs with no planner call) and
`loop.planner_example = calls` (where the sub-goals name every call, the example cut to its calls and run() alone
asked for). The ladder is recorded cold: a llama-server started for it, the machine otherwise idle.

The figures it stands for are the recorded ones (the replay keeps each call's tokens and seconds): every rung
verified, LLM seconds per verified task, generated tokens per planner reply; the replay re-runs the prompts,
validation, direct reuse, sandboxed physics, checks and the store, and must make the same calls, end each task
the same way and store the same skills under the same names. `tests/fixtures/replay/qwen2.5-coder-1.5b.*`, the
ladder recorded before both defaults, stays: the suites' learned conditions start from the library it stores.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from ladder_replay import CALLS, ladder_replay

from rvlab.agents import naming

pytestmark = pytest.mark.long

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
STEM = CALLS


def _expected() -> dict:
    return json.loads((FIXTURES / f"{STEM}.expected.json").read_text(encoding="utf-8"))


def _recorded_replies() -> list[tuple[str, str, int]]:
    """(role, reply text, generated tokens) of every recorded call."""
    rows = [json.loads(line) for line in (FIXTURES / f"{STEM}.jsonl").read_text(encoding="utf-8").splitlines()]
    return [(r["role"], r["response"]["text"], r["response"]["completion_tokens"]) for r in rows
            if r.get("kind") == "exchange" and r.get("response")]


@pytest.fixture(scope="module")
def replayed(tmp_path_factory) -> tuple[dict, Path]:
    """The replay, made once a session and shared with test_replay_suite's `direct` runs (tests/ladder_replay.py)."""
    made = ladder_replay(tmp_path_factory, CALLS)
    assert made.code == 0, made.err[-3000:]
    return made.summary, made.home


def test_the_ladder_replays_to_the_same_outcomes_calls_and_library(replayed):
    summary, home = replayed
    expected = _expected()
    assert summary["backend"] == "replay"
    got = [[t["name"], t["success"], t["attempts"], t["checks_passed"], t.get("reused") or ""] for t in summary["tasks"]]
    assert got == expected["outcomes"]
    assert sorted(p.name for p in (home / "library" / "skills").iterdir()) == expected["library"]
    assert summary["tokens_total"] == expected["tokens_total"]
    assert summary["solved_by_reuse"] == expected["solved_by_reuse"]
    assert summary["llm_time"]["total"]["calls"] == expected["llm_time"]["total"]["calls"]
    assert summary["llm_time"]["llm_s_per_verified_task"] == expected["llm_time"]["llm_s_per_verified_task"]
    # a task direct reuse did made no model call
    assert all(t["llm_calls"] == 0 for t in summary["tasks"] if t.get("reused") and t["attempts"] == 1)


def test_every_reply_is_run_alone_and_every_stored_skill_is_named_by_what_it_does(replayed):
    _, home = replayed
    replies = _recorded_replies()
    assert replies and all(role == "planner" for role, _, _ in replies)
    assert all("def run(" in text and "SKILL_METADATA" not in text for _, text, _ in replies)
    learned = [json.loads(p.read_text()) for p in (home / "library" / "skills").glob("*/v*.json")]
    learned = [r for r in learned if (r.get("provenance") or {}).get("source") != "seed"]
    assert learned
    assert not any(r["name"] == naming.UNNAMED for r in learned)  # the placeholder is never a stored name
