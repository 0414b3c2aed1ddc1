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
from recording_edit import without_exchanges_for

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
SUITE = Path(__file__).resolve().parents[1] / "scenes" / "suites" / "words.toml"


def words_exchanges(recording: Path, out: Path) -> Path:
    """A copy of `recording` with only its `words` exchanges, in their order (the derivation of every task)."""
    header, *lines = recording.read_text(encoding="utf-8").splitlines(keepends=True)
    out.write_text(header + "".join(l for l in lines if json.loads(l).get("role") == "words"), encoding="utf-8")
    return out


def rule_read(suite: Path) -> dict[str, str]:
    """The suite's requests the phrase rules read now, name -> words, each on the layout it starts from: no
    model is asked for them, so the recording's exchange for each is left out of the replay."""
    import tomllib

    from rvlab.goals.observe import seeded_observation
    from rvlab.tasks.given import prepare
    from rvlab.tasks.taskfile import TaskSpec

    suite_toml = tomllib.loads(suite.read_text(encoding="utf-8"))
    out = {}
    for t in suite_toml["tasks"]:
        obs = seeded_observation(t.get("scene", suite_toml.get("scene", "tabletop")), t.get("seed"))
        if prepare(TaskSpec(name=t["name"], description=t["description"]), obs).checks_origin == "phrase_rules":
            out[t["name"]] = t["description"]
    return out


def test_the_recorded_words_derive_the_same_checks(tmp_path):
    """Every request the model answered in the recording derives the same checks again; those the phrase rules
    read since (the rules of several clauses came after the recording, from generated phrasings) are read by the
    rules, to the checks in `derived_by_rules`, and no model is asked for them."""
    expected = json.loads((FIXTURES / "words-learned.expected.json").read_text())
    ruled = rule_read(SUITE)
    recorded_rules = {n for n, (origin, _) in expected["derived"].items() if origin == "phrase_rules"}
    since = {n: d for n, d in ruled.items() if n not in recorded_rules}
    assert set(since) == set(expected["derived_by_rules"])
    recording = without_exchanges_for(words_exchanges(FIXTURES / "words-learned.jsonl", tmp_path / "words.jsonl"),
                                      list(since.values()), tmp_path / "asked.jsonl")
    code, out, err = run_rvlab(["--auto", "--task-file", str(SUITE), "--dry-run", "--llm", "replay", "--replay",
                                str(recording), "--model", "qwen2.5-coder:1.5b", "--json",
                                "--home", str(tmp_path / "home")])
    assert code in (0, 1), err[-3000:]
    got = {t["name"]: [t["checks_origin"], t["checks"]] for t in json.loads(out)["tasks"]}
    assert {n: v for n, v in got.items() if n not in since} == \
        {n: v for n, v in expected["derived"].items() if n not in since}
    assert {n: got[n] for n in since} == expected["derived_by_rules"]
