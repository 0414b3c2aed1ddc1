"""Regression: a recorded real session with qwen2.5-coder:1.5b (OpenAI-compatible API of
../shared/tools/real-llm.sh, this CPU) of the ladder and what the curriculum builds past it replays to the same
decisions: the nine rungs, then what the model proposes past them from the curriculum's example (in this
recording, recorded at bdf0b99: two composites verified and one task failed after three attempts, all twelve
tasks run), and the run ends cleanly.
Recorded with the command in the expected file's "command". Only the model's answers are replayed; prompts,
parsing, validation, novelty, sandboxed runs, checks, verdicts and the one-skill-per-behaviour rule run for real.
A change to a prompt template makes the replay diverge with a message naming the request: re-record then.
"""

import json
from pathlib import Path

from inprocess import run_rvlab

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
PLAN_EVERY_ATTEMPT = {"RVLAB_LOOP__REUSE": "plan"}  # recorded planning every attempt: no direct reuse (loop.reuse)


def test_recorded_open_ended_run_replays_to_the_same_outcome_and_composition(tmp_path):
    expected = json.loads((FIXTURES / "open-curriculum.expected.json").read_text())
    code, out, err = run_rvlab(["--auto", "--llm", "replay", "--replay", str(FIXTURES / "open-curriculum.jsonl"),
                                "--model", "qwen2.5-coder:1.5b", "--tasks", "12", "--json", "--home", str(tmp_path)],
                               expected["env"] | PLAN_EVERY_ATTEMPT)
    assert code == 0, err[-3000:]
    summary = json.loads(out)
    got = [[t["name"], t["success"], t["attempts"], t["checks_passed"]] for t in summary["tasks"]]
    assert got == expected["outcomes"]
    assert summary["tokens_total"] == expected["tokens_total"]
    assert summary["finished_early"] == expected["finished_early"]
    names = [t["name"] for t in summary["tasks"] if not t["skipped"]]
    assert len(names) == len(set(names)) and not any("_round" in n for n in names)  # no task repeated
    difficulties = [t["difficulty"] for t in summary["tasks"] if t["success"]]
    assert difficulties == sorted(difficulties)  # never back down
    assert summary["composition"]["composed"] == expected["composition"]["composed"]
    assert [s["ref"] for s in summary["composition"]["skills"]] == [s["ref"] for s in expected["composition"]["skills"]]
