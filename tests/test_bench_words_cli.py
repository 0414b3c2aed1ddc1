"""`rvlab bench words` end to end: with the scripted backend and --json; with the real Ollama client and the
OpenAI-compatible client against the fake Ollama server answering the words role (the intended checks for all
but one phrasing, another object's for that one), recorded with --record and replayed with --llm replay to the
same outcomes. No real model: the fake's replies are made here from the bench's own phrasings."""

from __future__ import annotations

import json
import os
from pathlib import Path

from fake_ollama import FakeOllama, Reply
from inprocess import run_rvlab

from rvlab.bench.words_judge import ORIGINS, OUTCOMES, judge, skill_part
from rvlab.goals.observe import seeded_observation

DRAWS = ["--draws", "4", "--phrasings", "2", "--seed", "7", "--scenes", "tabletop,cubes_and_cylinders"]
ENV = {"RVLAB_CONFIG": os.devnull}


def _bench(home: Path, *args: str, env: dict | None = None) -> tuple[int, dict | None, str]:
    code, out, err = run_rvlab(["bench", "words", *DRAWS, "--json", "--home", str(home), *args], {**ENV, **(env or {})})
    return code, json.loads(out) if code == 0 else None, err


def _outcomes(result: dict) -> list[tuple[str, str, str]]:
    return [(r["text"], r["origin"], r["outcome"]) for r in result["results"]]


def test_the_scripted_bench_reports_every_phrasing_once_and_the_same_twice(tmp_path):
    code, result, err = _bench(tmp_path / "home", "--llm", "scripted")
    assert code == 0, err[-2000:]
    rows = result["results"]
    assert result["phrasings"] == len(rows) == 8 and result["backend"] == "scripted"
    assert sum(result["overall"][o] for o in OUTCOMES) == result["overall"]["n"] == 8
    assert set(result["by_origin"]) <= set(ORIGINS)
    assert sum(b["n"] for b in result["by_origin"].values()) == 8
    for r in rows:  # the stand-in reads requests with the phrase rules alone: nothing comes from a model
        assert r["origin"] in ("rules", "none") and r["outcome"] in OUTCOMES
        assert r["scene"] in ("tabletop", "cubes_and_cylinders") and r["intended"]
    again = _bench(tmp_path / "home2", "--llm", "scripted")[1]
    assert _outcomes(again) == _outcomes(result)


def test_a_bad_argument_is_one_line_naming_the_flag(tmp_path):
    for args, flag in ((["--draws", "0"], "--draws"), (["--scenes", "kitchen"], "--scenes"),
                       (["--phrasings", "-1"], "--phrasings"), (["--max-checks", "-2"], "--max-checks")):
        code, out, err = run_rvlab(["bench", "words", "--llm", "scripted", "--home", str(tmp_path), *args], ENV)
        assert code == 2 and out == "" and err.count("\n") == 1 and flag in err, (args, err)


def _swap(checks: list[dict], a: str, b: str) -> list[dict]:
    """The checks with objects a and b exchanged everywhere: another object where each was meant."""
    def one(v):
        return [one(x) for x in v] if isinstance(v, list) else b if v == a else a if v == b else v
    return [{k: one(v) for k, v in c.items()} for c in checks]


def _replies(result: dict) -> tuple[list[Reply], list[str], str]:
    """One words reply per phrasing the rules leave to the model, in the bench's order: its intended checks, but
    for the first whose checks with two objects swapped are a wrong goal (valid, solvable, not meant)."""
    replies, expected, wrong = [], [], ""
    for r in result["results"]:
        if r["origin"] == "rules":
            expected.append("meant" if r["outcome"] == "meant" else r["outcome"])
            continue
        obs = seeded_observation(r["scene"], r["seed"])
        checks = r["intended"]
        if not wrong:
            names = [n for n in obs["objects"] if json.dumps(checks).count(f'"{n}"')]
            others = [n for n in obs["objects"] if n not in names]
            for b in others + names[1:]:
                swapped = _swap(checks, names[0], b)
                if judge(checks, swapped, obs, skill_part(checks, obs) or ()).outcome == "wrong":
                    checks, wrong = swapped, r["text"]
                    break
        expected.append("wrong" if r["text"] == wrong else "meant")
        replies.append(Reply(text=json.dumps({"name": "words_task", "description": r["text"],
                                              "success_criteria": r["text"], "checks": checks, "difficulty": 2,
                                              "required_skills": []})))
    return replies, expected, wrong


def test_the_real_clients_against_the_fake_server_recorded_and_replayed(tmp_path, monkeypatch):
    # the phrase rules read nearly every generated phrasing: those of one piece are left to the model here, so
    # that the model's part of the bench is exercised whatever the rules read
    from rvlab.tasks import given

    from rvlab.goals.phrases.clauses import request_text, strong_pieces

    texts = [r["text"] for r in _bench(tmp_path / "all", "--llm", "scripted")[1]["results"]]
    # a request of one piece is one words call (rvlab.agents.words), so each reply below answers one phrasing
    asked = [t for t in texts if len(strong_pieces(request_text(t))) == 1]
    rules = given.checks_from_request
    monkeypatch.setattr(given, "checks_from_request",
                        lambda text, obs, seen=None: None if text in asked else rules(text, obs, seen))
    scripted = _bench(tmp_path / "s", "--llm", "scripted")[1]
    replies, expected, wrong = _replies(scripted)
    assert replies and wrong  # some phrasings go to the model, and one of them gets a wrong goal back
    runs = {}
    for backend, env in (("ollama", lambda f: {"OLLAMA_HOST": f.url}),
                         ("openai", lambda f: {"RVLAB_LLM__OPENAI_BASE_URL": f.url + "/v1"})):
        with FakeOllama() as fake:
            fake.queue(*replies)
            code, result, err = _bench(tmp_path / backend, "--llm", backend, "--model", "qwen2.5-coder:1.5b",
                                       "--record", str(tmp_path / f"{backend}.jsonl"), env=env(fake))
            assert code == 0, err[-2000:]
            assert len(fake.chat_requests()) == len(replies)  # one words call each, no re-ask
        assert [r["outcome"] for r in result["results"]] == expected, backend
        model = [r for r in result["results"] if r["origin"] == "model"]
        assert len(model) == len(replies) and result["by_origin"]["model"]["wrong"] == 1
        assert result["wrong_examples"][0]["text"] == wrong and result["llm_calls"] == len(replies)
        runs[backend] = result
    code, replayed, err = _bench(tmp_path / "r", "--llm", "replay", "--replay", str(tmp_path / "openai.jsonl"))
    assert code == 0, err[-2000:]
    assert _outcomes(replayed) == _outcomes(runs["openai"]) == _outcomes(runs["ollama"])
    assert [r["derived"] for r in replayed["results"]] == [r["derived"] for r in runs["openai"]["results"]]
