"""What the servers report about each call's time reaches `extra["server_timing"]`, through the real clients
(the official `ollama` client and our httpx code) against the fake servers; the run's totals per role; and the
request options that keep the model loaded and end replies early (keep_alive, stop, max_tokens)."""

from __future__ import annotations

from typing import Any, Iterator

import pytest

from fake_ollama import FakeOllama, Reply
from rvlab.agents.llm.base import Message
from rvlab.agents.llm.ollama_backend import OllamaBackend
from rvlab.agents.llm.openai_backend import OpenAIBackend
from rvlab.agents.llm.replay import RecordingBackend, ReplayBackend
from rvlab.agents.llm.timing import LLMTime, describe_llm_time
from rvlab.agents.planner import extract_code
from rvlab.config import FENCE_END, LLMSettings

MSGS = [Message("system", "You write skills."), Message("user", "Place the red cube.")]
CODE = '```python\nSKILL_METADATA = {"name": "place"}\n\ndef run(robot):\n    return True\n```'


@pytest.fixture
def fake() -> Iterator[FakeOllama]:
    with FakeOllama() as server:
        yield server


def ollama(fake: FakeOllama, stream: bool = True, **knobs: Any) -> OllamaBackend:
    llm = LLMSettings(ollama_host=fake.url, timeout_s=5.0, retries=0)
    for key, value in knobs.items():
        setattr(llm, key, value)
    return OllamaBackend(llm, stream=stream)


def openai(fake: FakeOllama, stream: bool = True, **knobs: Any) -> OpenAIBackend:
    llm = LLMSettings(openai_base_url=fake.url + "/v1", timeout_s=5.0, retries=0)
    for key, value in knobs.items():
        setattr(llm, key, value)
    return OpenAIBackend(llm, stream=stream)


def ask(backend: Any, role: str = "planner", **kw: Any) -> Any:
    return backend.complete(role, MSGS, temperature=0.2, max_tokens=kw.pop("max_tokens", 200), model="", **kw)


# ---- Ollama ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("stream", [True, False])
def test_ollama_durations_are_recorded_in_seconds_with_what_the_count_means(fake: FakeOllama, stream: bool) -> None:
    fake.queue(Reply(text="done", prompt_eval_count=1200, eval_count=80, ollama_timing={
        "total_duration": 9_500_000_000, "load_duration": 250_000_000, "prompt_eval_duration": 6_000_000_000,
        "eval_duration": 3_200_000_000}))
    timing = ask(ollama(fake, stream)).extra["server_timing"]
    assert timing["api"] == "ollama" and timing["prompt_counted"] == "evaluated"
    assert (timing["prompt_evaluated"], timing["completion_tokens"]) == (1200, 80)
    assert (timing["prompt_eval_s"], timing["generation_s"], timing["load_s"], timing["server_total_s"]) == \
        (6.0, 3.2, 0.25, 9.5)
    assert timing["prompt_cached"] is None and timing["prompt_tokens"] is None  # Ollama does not say
    assert timing["reported"]["prompt_eval_duration"] == 6_000_000_000


def test_a_proxy_that_sends_one_eval_duration_gives_no_split(fake: FakeOllama) -> None:
    """What /work/shared/tools/ollama_shim.py sends: eval_duration = total_duration, no prompt_eval_duration and
    no load_duration; the whole call is then not passed off as generation time."""
    fake.queue(Reply(text="done", ollama_timing={"total_duration": 4_000_000_000, "eval_duration": 4_000_000_000,
                                                 "prompt_eval_duration": None, "load_duration": None}))
    r = ask(ollama(fake))
    timing = r.extra["server_timing"]
    assert timing["prompt_eval_s"] is None and timing["generation_s"] is None and timing["server_total_s"] == 4.0
    assert timing["prompt_counted"] == "proxy" and timing["prompt_evaluated"] is None  # the shim's count is all tokens
    totals = LLMTime()
    totals.add("planner", r.latency_s, r.extra, r.prompt_tokens, r.completion_tokens)
    line = describe_llm_time(totals.summary(verified=1))
    assert "prompt evaluation vs generation not reported" in line and "cached share not reported" in line


def test_ollama_requests_keep_the_model_loaded_and_stop_after_the_code_block(fake: FakeOllama) -> None:
    fake.queue(Reply(text=CODE + "\nThis skill places the cube.\n"), Reply(text="ok"), Reply(text="ok"))
    r = ask(ollama(fake))
    ask(ollama(fake, ollama_keep_alive="600"))
    ask(ollama(fake, ollama_keep_alive=""))
    bodies = [q.body for q in fake.chat_requests()]
    assert bodies[0]["keep_alive"] == "30m" and bodies[1]["keep_alive"] == 600 and "keep_alive" not in bodies[2]
    assert bodies[0]["options"]["stop"] == [FENCE_END] and bodies[0]["options"]["num_predict"] == 200
    # the server ended the reply at the closing fence: the prose after it was never generated, the code is whole
    assert "This skill" not in r.text and r.text.startswith("```python\n")
    code, problems = extract_code(r.text)
    assert problems == [] and code.endswith("return True\n") and "SKILL_METADATA" in code


def test_the_stop_does_not_cut_a_reply_that_ends_at_its_fence_or_the_opening_fence(fake: FakeOllama) -> None:
    fake.queue(Reply(text=CODE), Reply(text='```json\n{"success": true}\n```'))
    assert ask(ollama(fake)).text == CODE
    assert ask(ollama(fake), role="critic").text == '```json\n{"success": true}\n```'


def test_a_role_without_stop_sequences_sends_none(fake: FakeOllama) -> None:
    llm = LLMSettings(ollama_host=fake.url, timeout_s=5.0, retries=0)
    llm.roles["planner"].stop = []
    fake.queue(Reply(text=CODE + "\nprose"))
    assert ask(OllamaBackend(llm)).text == CODE + "\nprose"
    assert "stop" not in fake.chat_requests()[0].body["options"]


# ---- OpenAI-compatible (llama.cpp) -------------------------------------------------------------------------


@pytest.mark.parametrize("stream", [True, False])
def test_openai_usage_cached_tokens_and_llama_cpp_timings(fake: FakeOllama, stream: bool) -> None:
    fake.queue(Reply(text="done", prompt_eval_count=1500, eval_count=90, cached_tokens=1400, llama_timings=True,
                     prompt_ms=800.0, predicted_ms=7500.0))
    r = ask(openai(fake, stream))
    timing = r.extra["server_timing"]
    assert timing["api"] == "openai" and timing["prompt_counted"] == "all" and r.prompt_tokens == 1500
    assert (timing["prompt_tokens"], timing["prompt_cached"], timing["prompt_evaluated"]) == (1500, 1400, 100)
    assert (timing["prompt_eval_s"], timing["generation_s"], timing["completion_tokens"]) == (0.8, 7.5, 90)
    assert timing["reported"]["timings"]["cache_n"] == 1400
    body = fake.chat_requests()[0].body
    assert body["stop"] == [FENCE_END] and body["max_tokens"] == 200


def test_openai_without_details_or_timings_leaves_the_cache_unknown(fake: FakeOllama) -> None:
    fake.queue(Reply(text="done", prompt_eval_count=300, eval_count=5))
    timing = ask(openai(fake)).extra["server_timing"]
    assert timing["prompt_tokens"] == 300 and timing["prompt_cached"] is None and timing["prompt_eval_s"] is None


def test_a_server_that_rejects_stop_is_asked_again_without_it() -> None:
    with FakeOllama(openai_reject=("stop",)) as old:
        old.queue(Reply(text=CODE + "\nprose"))
        r = ask(openai(old))
        assert r.extra["dropped_fields"] == ["stop"] and r.text.endswith("prose")
        assert "stop" not in old.chat_requests()[-1].body


# ---- totals, recordings -----------------------------------------------------------------------------------


def test_totals_per_role_cached_share_and_seconds_per_verified_task(fake: FakeOllama) -> None:
    fake.queue(Reply(text="a", prompt_eval_count=1000, cached_tokens=0, llama_timings=True, prompt_ms=4000.0,
                     predicted_ms=2000.0),
               Reply(text="b", prompt_eval_count=1000, cached_tokens=900, llama_timings=True, prompt_ms=500.0,
                     predicted_ms=2000.0),
               Reply(text="c", prompt_eval_count=400, cached_tokens=100, llama_timings=True, prompt_ms=300.0,
                     predicted_ms=1000.0))
    backend, totals = openai(fake), LLMTime()
    for role in ("planner", "planner", "reflection"):
        r = ask(backend, role=role)
        totals.add(role, r.latency_s, r.extra, r.prompt_tokens, r.completion_tokens)
    summary = totals.summary(verified=2)
    planner, total = summary["per_role"]["planner"], summary["total"]
    assert planner["calls"] == 2 and planner["cached_share"] == 0.45 and planner["prompt_eval_s"] == 4.5
    assert total["cached_share"] == round(1000 / 2400, 4) and total["generation_s"] == 5.0
    assert total["prompt_tokens_evaluated"] == 100 + 1000 + 300 and total["split_calls"] == 3
    assert summary["llm_s_per_verified_task"] == pytest.approx(total["llm_s"] / 2, abs=0.006)  # both rounded
    assert "all prompt tokens" in summary["counts"]["all"]
    assert "41.7%" in describe_llm_time(summary)


def test_recordings_keep_the_timings_and_a_replay_reports_them(fake: FakeOllama, tmp_path: Any) -> None:
    fake.queue(Reply(text="done", prompt_eval_count=50, ollama_timing={"prompt_eval_duration": 2_000_000_000}))
    path = tmp_path / "rec.jsonl"
    recorder = RecordingBackend(ollama(fake), path)
    ask(recorder)
    recorder.close()
    replayed = ask(ReplayBackend(path))
    assert replayed.extra["server_timing"]["prompt_eval_s"] == 2.0
    assert LLMTime().add_records([{"role": "planner", "latency_s": 1.0, "extra": replayed.extra}]).summary(1)[
        "total"]["prompt_eval_s"] == 2.0
