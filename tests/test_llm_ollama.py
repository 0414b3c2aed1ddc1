"""The Ollama backend, through the real `ollama` client, against a fake Ollama server on loopback."""

from __future__ import annotations

from typing import Iterator

import pytest
from fake_ollama import DEFAULT_MODEL, FakeOllama, Reply, closed_port, estimate_prompt_tokens

from rvlab.agents.llm.base import LLMError, Message
from rvlab.agents.llm.ollama_backend import OllamaBackend, normalize_host
from rvlab.config import LLMSettings

MSGS = [Message("system", "You write robot skills."), Message("user", "Pick up the red cube.")]
SCHEMA = {"type": "object", "properties": {"success": {"type": "boolean"}}, "required": ["success"]}


@pytest.fixture
def fake() -> Iterator[FakeOllama]:
    with FakeOllama() as server:
        yield server
        assert server.errors == [], server.errors


def make(host: str, *, sleeps: list[float] | None = None, stream: bool = True, **knobs: object) -> OllamaBackend:
    llm = LLMSettings(ollama_host=host, timeout_s=5.0, retries=2)
    for key, value in knobs.items():
        setattr(llm, key, value)
    record = sleeps if sleeps is not None else []
    return OllamaBackend(llm, stream=stream, backoff_s=0.5, sleep=record.append)


def ask(backend: OllamaBackend, messages: list[Message] = MSGS, **kw: object):
    args = {"temperature": 0.25, "max_tokens": 200, "model": "", **kw}
    return backend.complete("planner", messages, **args)  # type: ignore[arg-type]


# ---- happy paths ---------------------------------------------------------------------------------------------


def test_streaming_delivers_tokens_and_server_counters(fake: FakeOllama) -> None:
    fake.queue(Reply(text="def run(robot):\n    return True\n", prompt_eval_count=123, eval_count=45))
    tokens: list[str] = []
    r = ask(make(fake.url), on_token=tokens.append)
    assert r.text == "def run(robot):\n    return True\n"
    assert "".join(tokens) == r.text and len(tokens) > 1
    assert (r.prompt_tokens, r.completion_tokens, r.total_tokens) == (123, 45, 168)
    assert r.backend == "ollama" and r.model == DEFAULT_MODEL and r.latency_s >= 0
    assert r.extra["done_reason"] == "stop" and r.extra["attempts"] == 1
    body = fake.chat_requests()[0].body
    assert body["stream"] is True and body["model"] == DEFAULT_MODEL
    assert body["options"] == {"temperature": 0.25, "num_predict": 200, "num_ctx": 8192, "stop": ["\n```\n"]}
    assert body["keep_alive"] == "30m"
    assert body["messages"][1] == {"role": "user", "content": "Pick up the red cube."}
    assert "format" not in body


def test_non_streaming_gives_the_same_answer(fake: FakeOllama) -> None:
    fake.queue(Reply(text="hello robot world", prompt_eval_count=10, eval_count=3))
    tokens: list[str] = []
    r = ask(make(fake.url, stream=False), on_token=tokens.append)
    assert r.text == "hello robot world" and tokens == ["hello robot world"]
    assert (r.prompt_tokens, r.completion_tokens) == (10, 3)
    assert fake.chat_requests()[0].body["stream"] is False


def test_counts_come_from_the_server_and_add_up(fake: FakeOllama) -> None:
    backend = make(fake.url)
    fake.queue(Reply(text="one two three"), Reply(text="four five"))
    first, second = ask(backend), ask(backend, max_tokens=50)
    assert first.prompt_tokens == estimate_prompt_tokens([{"content": m.content} for m in MSGS])
    assert (first.completion_tokens, second.completion_tokens) == (3, 2)
    assert fake.totals == {"prompt_eval_count": first.prompt_tokens + second.prompt_tokens, "eval_count": 5}


def test_json_schema_is_sent_as_format_unless_structured_output_is_off(fake: FakeOllama) -> None:
    fake.queue(Reply(text='{"success": true}'), Reply(text='{"success": true}'))
    ask(make(fake.url), json_schema=SCHEMA)
    ask(make(fake.url, structured_output=False), json_schema=SCHEMA)
    first, second = fake.chat_requests()
    assert first.body["format"] == SCHEMA
    assert "format" not in second.body


def test_role_model_and_num_predict_limit(fake: FakeOllama) -> None:
    fake.models.append("critic-model:7b")
    fake.queue(Reply(text="a b c d e f g h"))
    r = ask(make(fake.url), model="critic-model:7b", max_tokens=3)
    assert r.model == "critic-model:7b" and r.text == "a b c " and r.completion_tokens == 3
    assert r.extra["done_reason"] == "length" and "max_tokens=3" in r.extra["truncated"]


def test_list_models_and_describe(fake: FakeOllama) -> None:
    fake.models.append("llama3.2:latest")
    backend = make(fake.url)
    assert backend.list_models() == sorted([DEFAULT_MODEL, "llama3.2:latest"])
    backend.llm.roles["planner"].model = "llama3.2:latest"
    assert backend.describe() == f"ollama {DEFAULT_MODEL}, planner: llama3.2:latest at {fake.url}"
    assert backend.name == "ollama"


# ---- errors and retries ---------------------------------------------------------------------------------


def test_server_down_names_ollama_serve_and_is_not_retried() -> None:
    sleeps: list[float] = []
    host = f"http://127.0.0.1:{closed_port()}"
    for stream in (True, False):
        with pytest.raises(LLMError) as info:
            ask(make(host, sleeps=sleeps, stream=stream))
        assert f"cannot reach Ollama at {host}" in str(info.value)
        assert "ollama serve" in info.value.fix and "OLLAMA_HOST" in info.value.fix
        assert not info.value.transient
    with pytest.raises(LLMError, match="cannot reach Ollama"):
        make(host).list_models()
    assert sleeps == []


def test_missing_model_says_ollama_pull(fake: FakeOllama) -> None:
    sleeps: list[float] = []
    with pytest.raises(LLMError) as info:
        ask(make(fake.url, sleeps=sleeps), model="nope:1b")
    assert 'model "nope:1b" not found, try pulling it first' in str(info.value)
    assert "ollama pull nope:1b" in info.value.fix
    assert not info.value.transient and sleeps == []


def test_500_then_success_is_retried_with_backoff(fake: FakeOllama) -> None:
    sleeps: list[float] = []
    fake.queue(Reply(status=500, error="llama runner process has terminated"), Reply(text="recovered"))
    r = ask(make(fake.url, sleeps=sleeps))
    assert r.text == "recovered" and r.extra["attempts"] == 2
    assert "llama runner process has terminated" in r.extra["retried_errors"][0]
    assert sleeps == [0.5]
    assert len(fake.chat_requests()) == 2


def test_persistent_500_gives_up_after_the_configured_retries(fake: FakeOllama) -> None:
    sleeps: list[float] = []
    fake.default = Reply(status=503, error="server busy")
    with pytest.raises(LLMError) as info:
        ask(make(fake.url, sleeps=sleeps, retries=2))
    assert "status 503" in str(info.value) and "gave up after 3 attempts" in str(info.value)
    assert info.value.transient
    assert sleeps == [0.5, 1.0]  # exponential
    assert len(fake.chat_requests()) == 3


def test_timeout_names_the_setting_to_raise(fake: FakeOllama) -> None:
    fake.queue(Reply(stall=True))
    with pytest.raises(LLMError) as info:
        ask(make(fake.url, timeout_s=0.2, retries=0))
    assert "sent nothing for 0.2 s" in str(info.value) and "llm.timeout_s" in str(info.value)
    assert "llm.timeout_s" in info.value.fix and info.value.transient


def test_timeout_then_success_is_retried(fake: FakeOllama) -> None:
    fake.queue(Reply(stall=True), Reply(text="late but fine"))
    r = ask(make(fake.url, timeout_s=0.2, retries=1))
    assert r.text == "late but fine" and r.extra["attempts"] == 2


def test_connection_dropped_mid_stream_is_retried(fake: FakeOllama) -> None:
    fake.queue(Reply(text="partial answer here", drop_after=1), Reply(text="full answer"))
    tokens: list[str] = []
    r = ask(make(fake.url), on_token=tokens.append)
    assert r.text == "full answer" and r.extra["attempts"] == 2
    assert "connection to Ollama" in r.extra["retried_errors"][0]
    assert tokens[0] == "partial " and "".join(tokens[1:]) == "full answer"  # the stream restarted


def test_error_line_inside_the_stream(fake: FakeOllama) -> None:
    fake.default = Reply(text="a b", mid_stream_error="an error was encountered while running the model")
    with pytest.raises(LLMError) as info:
        ask(make(fake.url, retries=0))
    assert "mid-stream" in str(info.value) and "while running the model" in str(info.value)


@pytest.mark.parametrize("stream", [True, False])
def test_malformed_output_is_reported(fake: FakeOllama, stream: bool) -> None:
    fake.queue(Reply(text="one two three", malformed=True))
    with pytest.raises(LLMError) as info:
        ask(make(fake.url, stream=stream, retries=0))
    assert "malformed response" in str(info.value) and "llm.ollama_host" in info.value.fix
    assert not info.value.transient


def test_empty_output_is_retried_then_reported(fake: FakeOllama) -> None:
    fake.queue(Reply(text=""), Reply(text="something"))
    assert ask(make(fake.url)).text == "something"
    fake.default = Reply(text="   ")
    with pytest.raises(LLMError) as info:
        ask(make(fake.url, retries=1))
    assert "returned empty output" in str(info.value) and "gave up after 2 attempts" in str(info.value)


def test_thinking_without_an_answer_says_raise_max_tokens(fake: FakeOllama) -> None:
    fake.queue(Reply(text="", thinking="Let me think about the cube...", done_reason="length", eval_count=200))
    with pytest.raises(LLMError) as info:
        ask(make(fake.url, retries=0))
    assert "thinking" in str(info.value) and "max_tokens" in info.value.fix


# ---- context overflow ---------------------------------------------------------------------------------------


def test_context_overflow_error_from_the_server(fake: FakeOllama) -> None:
    fake.queue(Reply(status=400, error="the input length exceeds the context length"))
    with pytest.raises(LLMError) as info:
        ask(make(fake.url))
    assert "context window" in str(info.value) and "exceeds the context length" in str(info.value)
    assert "llm.ollama_num_ctx" in info.value.fix and not info.value.transient


def test_silent_truncation_of_a_long_prompt_is_detected(fake: FakeOllama) -> None:
    long = [Message("system", "robot API spec " * 300), Message("user", "stack the cubes")]
    with pytest.raises(LLMError) as info:
        ask(make(fake.url, ollama_num_ctx=512), long)
    assert "num_ctx=512" in str(info.value) and "Ollama kept only" in str(info.value)
    assert "loop.top_k" in info.value.fix and "llm.ollama_num_ctx" in info.value.fix
    assert fake.chat_requests()[0].body["options"]["num_ctx"] == 512


def test_prompt_filling_the_window_or_length_without_output(fake: FakeOllama) -> None:
    fake.queue(Reply(text="x", prompt_eval_count=8192))
    with pytest.raises(LLMError, match="prompt_eval_count=8192 reached num_ctx=8192"):
        ask(make(fake.url))
    fake.queue(Reply(text="", done_reason="length", eval_count=0, prompt_eval_count=2048))
    with pytest.raises(LLMError, match="stopped \\('length'\\) before writing anything"):
        ask(make(fake.url, ollama_num_ctx=0))
    assert "num_ctx" not in fake.chat_requests()[-1].body["options"]  # 0 = the server's default


def test_on_token_exceptions_propagate_unchanged(fake: FakeOllama) -> None:
    class Cancelled(ValueError):
        pass

    def cancel(_: str) -> None:
        raise Cancelled("user pressed stop")

    fake.queue(Reply(text="a b c"))
    with pytest.raises(Cancelled):
        ask(make(fake.url), on_token=cancel)


def test_normalize_host_follows_ollamas_rules() -> None:
    assert normalize_host("127.0.0.1") == "http://127.0.0.1:11434"
    assert normalize_host(":5000") == "http://127.0.0.1:5000"
    assert normalize_host("http://example.com") == "http://example.com:80"
    assert normalize_host("https://example.com/") == "https://example.com:443"
    assert normalize_host("http://127.0.0.1:11434/") == "http://127.0.0.1:11434"
    assert normalize_host("") == "http://127.0.0.1:11434"


def test_fake_speaks_the_real_clients_show_and_version(fake: FakeOllama) -> None:
    """Guards the fake itself: the official client's pydantic models must accept what it sends."""
    import httpx
    import ollama

    client = make(fake.url).client
    shown = client.show(DEFAULT_MODEL)
    assert shown.modelinfo is not None and shown.modelinfo["qwen2.context_length"] == fake.context_length
    assert shown.details is not None and shown.details.family == "qwen2"
    with pytest.raises(ollama.ResponseError) as info:
        client.show("absent:1b")
    assert info.value.status_code == 404 and "absent:1b" in info.value.error
    assert httpx.get(fake.url + "/api/version").json() == {"version": fake.version}
