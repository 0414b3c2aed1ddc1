"""Regression: the words the real qwen2.5-coder:1.5b turned into checks on the held-out words suite
(scenes/suites/words.toml: tasks given only as words, each with a hidden judge) derive the same checks again.

The recording is the whole evaluation run (from the ladder-learned library, --no-store, direct reuse; figures
and the command in the expected file); this test replays its `words` exchanges (the request prompt, re-asks
included) through `--dry-run`, so the phrase rules, the request prompt and its schema, the selectors and the
validation run for real, with no physics run. A change to the request prompt or the suite makes the replay
diverge with a message naming the request: re-record then.
"""

from __future__ import annotations

import json
from pathlib import Path

from inprocess import run_rvlab

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
SUITE = Path(__file__).resolve().parents[1] / "scenes" / "suites" / "words.toml"


def words_exchanges(recording: Path, out: Path) -> Path:
    """A copy of `recording` with only its `words` exchanges, in their order (the derivation of every task)."""
    header, *lines = recording.read_text(encoding="utf-8").splitlines(keepends=True)
    out.write_text(header + "".join(l for l in lines if json.loads(l).get("role") == "words"), encoding="utf-8")
    return out


def test_the_recorded_words_derive_the_same_checks(tmp_path):
    expected = json.loads((FIXTURES / "words-learned.expected.json").read_text())
    recording = words_exchanges(FIXTURES / "words-learned.jsonl", tmp_path / "words.jsonl")
    code, out, err = run_rvlab(["--auto", "--task-file", str(SUITE), "--dry-run", "--llm", "replay", "--replay",
                                str(recording), "--model", "qwen2.5-coder:1.5b", "--json",
                                "--home", str(tmp_path / "home")])
    assert code in (0, 1), err[-3000:]
    got = {t["name"]: [t["checks_origin"], t["checks"]] for t in json.loads(out)["tasks"]}
    assert got == expected["derived"]
