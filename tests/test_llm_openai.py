"""The OpenAI-compatible backend over httpx, against the fake server's /v1 endpoints (SSE and JSON)."""

from __future__ import annotations

from typing import Iterator

import pytest
from fake_ollama import DEFAULT_MODEL, FakeOllama, Reply, closed_port

from rvlab.agents.llm.base import LLMError, Message
from rvlab.agents.llm.openai_backend import ESTIMATE_NOTE, OpenAIBackend
from rvlab.config import LLMSettings

MSGS = [Message("system", "You judge robot runs."), Message("user", "Did the cube end in the box?")]
SCHEMA = {"type": "object", "properties": {"success": {"type": "boolean"}}}


@pytest.fixture
def fake() -> Iterator[FakeOllama]:
    with FakeOllama(api_key="sk-test") as server:
        yield server
        assert server.errors == [], server.errors


def make(base: str, *, sleeps: list[float] | None = None, stream: bool = True, **knobs: object) -> OpenAIBackend:
    llm = LLMSettings(openai_base_url=base, openai_api_key="sk-test", timeout_s=5.0, retries=2)
    for key, value in knobs.items():
        setattr(llm, key, value)
    return OpenAIBackend(llm, stream=stream, backoff_s=0.25, sleep=(sleeps if sleeps is not None else []).append)


def ask(backend: OpenAIBackend, **kw: object):
    args = {"temperature": 0.1, "max_tokens": 100, "model": "", **kw}
    return backend.complete("critic", MSGS, **args)  # type: ignore[arg-type]


def test_streaming_sse_with_usage(fake: FakeOllama) -> None:
    fake.queue(Reply(text='{"success": true, "reasoning": "z=0.03"}', prompt_eval_count=77, eval_count=9))
    tokens: list[str] = []
    r = ask(make(fake.url + "/v1"), on_token=tokens.append, json_schema=SCHEMA)
    assert r.text == '{"success": true, "reasoning": "z=0.03"}' and "".join(tokens) == r.text
    assert (r.prompt_tokens, r.completion_tokens) == (77, 9)
    assert r.backend == "openai" and r.model == DEFAULT_MODEL and "usage_estimated" not in r.extra
    req = fake.chat_requests()[0]
    assert req.headers["Authorization"] == "Bearer sk-test"
    assert req.body["stream"] is True and req.body["stream_options"] == {"include_usage": True}
    assert req.body["response_format"]["json_schema"]["schema"] == SCHEMA
    assert (req.body["temperature"], req.body["max_tokens"]) == (0.1, 100)


def test_non_streaming_json(fake: FakeOllama) -> None:
    fake.queue(Reply(text="plain answer", prompt_eval_count=5, eval_count=2))
    r = ask(make(fake.url + "/v1/", stream=False))
    assert r.text == "plain answer" and (r.prompt_tokens, r.completion_tokens) == (5, 2)
    assert fake.chat_requests()[0].body["stream"] is False


@pytest.mark.parametrize("stream", [True, False])
def test_missing_usage_is_estimated_and_marked(fake: FakeOllama, stream: bool) -> None:
    fake.queue(Reply(text="x" * 40, usage=False))
    r = ask(make(fake.url + "/v1", stream=stream))
    assert r.completion_tokens == 10 and r.prompt_tokens > 0
    assert r.extra["usage_estimated"] == ESTIMATE_NOTE


def test_a_server_rejecting_stream_options_gets_requests_without_it(fake: FakeOllama) -> None:
    fake.openai_reject = ("stream_options",)
    backend = make(fake.url + "/v1")
    fake.queue(Reply(text="first"), Reply(text="second"))
    r = ask(backend)
    assert r.text == "first" and r.extra["dropped_fields"] == ["stream_options"]
    assert r.extra["usage_estimated"] == ESTIMATE_NOTE  # no usage without stream_options
    assert ask(backend).text == "second"
    assert [("stream_options" in q.body) for q in fake.chat_requests()] == [True, False, False]


def test_bad_key_and_missing_model(fake: FakeOllama) -> None:
    backend = make(fake.url + "/v1", openai_api_key="wrong")
    with pytest.raises(LLMError) as info:
        ask(backend)
    assert "refused the API key" in str(info.value) and "openai_api_key" in info.value.fix
    with pytest.raises(LLMError) as info:
        ask(make(fake.url + "/v1"), model="ghost")
    assert "'ghost' is not available" in str(info.value) and "/models" in info.value.fix


def test_wrong_base_url_says_v1(fake: FakeOllama) -> None:
    with pytest.raises(LLMError) as info:
        ask(make(fake.url))
    assert "does not exist" in str(info.value) and "/v1" in info.value.fix


def test_500_then_success_and_server_down(fake: FakeOllama) -> None:
    sleeps: list[float] = []
    fake.queue(Reply(status=500, error="boom"), Reply(text="ok now"))
    r = ask(make(fake.url + "/v1", sleeps=sleeps))
    assert r.text == "ok now" and r.extra["attempts"] == 2 and sleeps == [0.25]
    with pytest.raises(LLMError) as info:
        ask(make(f"http://127.0.0.1:{closed_port()}/v1", sleeps=sleeps))
    assert "cannot reach the OpenAI-compatible server" in str(info.value) and not info.value.transient
    assert sleeps == [0.25]


def test_timeout_and_dropped_stream(fake: FakeOllama) -> None:
    fake.queue(Reply(stall=True))
    with pytest.raises(LLMError) as info:
        ask(make(fake.url + "/v1", timeout_s=0.2, retries=0))
    assert "llm.timeout_s" in str(info.value) and info.value.transient
    fake.queue(Reply(text="a b c", drop_after=1), Reply(text="whole"))
    assert ask(make(fake.url + "/v1")).text == "whole"


def test_context_overflow_and_malformed(fake: FakeOllama) -> None:
    fake.queue(Reply(status=400, error="This model's maximum context length is 4096 tokens. However, you "
                     "requested 5000 tokens"))
    with pytest.raises(LLMError) as info:
        ask(make(fake.url + "/v1"))
    assert "context window" in str(info.value) and "loop.top_k" in info.value.fix
    fake.queue(Reply(text="one two", malformed=True))
    with pytest.raises(LLMError, match="malformed response"):
        ask(make(fake.url + "/v1", retries=0))
    fake.queue(Reply(text="", done_reason="length"))
    with pytest.raises(LLMError, match="before writing anything"):
        ask(make(fake.url + "/v1"))


def test_list_models_and_describe(fake: FakeOllama) -> None:
    backend = make(fake.url + "/v1")
    assert backend.list_models() == [DEFAULT_MODEL]
    assert backend.describe() == f"openai-compatible {DEFAULT_MODEL} at {fake.url}/v1"
