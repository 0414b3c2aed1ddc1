"""Every LLM call ends in bounded time and memory, whatever the server does: a trickle, a stream that never
ends, a flood of bytes, a reply that ignores the token limit, a stall. Both HTTP backends, through their real
clients, against the fake Ollama server on loopback (tests/fake_ollama.py). Each ends with one clear line
naming the setting (llm.deadline_s, llm.reply_chars_per_token)."""

from __future__ import annotations

import resource
import threading
import time
from typing import Any, Callable, Iterator

import pytest
from fake_ollama import FakeOllama, Reply

from rvlab.agents.llm.base import LLMError, Message
from rvlab.agents.llm.ollama_backend import OllamaBackend
from rvlab.agents.llm.openai_backend import OpenAIBackend
from rvlab.config import ConfigError, LLMSettings, Settings, validate

MSGS = [Message("system", "You write robot skills."), Message("user", "Pick up the red cube.")]
BOUND_S = 90.0  # generous: only says the call ended at all, never how fast


@pytest.fixture
def fake() -> Iterator[FakeOllama]:
    with FakeOllama(stall_max_s=60.0) as server:
        yield server
        assert server.errors == [], server.errors


def backend(kind: str, fake: FakeOllama, *, stream: bool = True, **knobs: Any) -> Any:
    llm = LLMSettings(ollama_host=fake.url, openai_base_url=fake.url + "/v1", timeout_s=20.0, retries=0)
    for key, value in knobs.items():
        setattr(llm, key, value)
    if kind == "ollama":
        return OllamaBackend(llm, stream=stream, backoff_s=0.5, sleep=lambda s: None)
    return OpenAIBackend(llm, stream=stream, backoff_s=0.5, sleep=lambda s: None)


def ask_bounded(b: Any, max_tokens: int = 50) -> dict[str, Any]:
    """Run one call in a thread and wait for it at most BOUND_S: the test fails (rather than hangs) if the
    call never ends."""
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["response"] = b.complete("planner", MSGS, temperature=0.2, max_tokens=max_tokens, model="")
        except BaseException as exc:  # noqa: BLE001 - reported to the test
            box["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(BOUND_S)
    assert not thread.is_alive(), "the LLM call did not end"
    return box


def llm_error(box: dict[str, Any]) -> LLMError:
    assert "error" in box, f"expected an LLMError, got {box.get('response')!r}"
    err = box["error"]
    assert isinstance(err, LLMError), repr(err)
    text = str(err)
    assert "\n" not in text and len(text) < 600, text  # one clear line
    return err


def wait_for(condition: Callable[[], bool], limit_s: float = 30.0) -> None:
    end = time.monotonic() + limit_s
    while not condition() and time.monotonic() < end:
        time.sleep(0.05)


KINDS = ["ollama", "openai"]


@pytest.mark.parametrize("kind", KINDS)
def test_a_trickle_ends_at_the_deadline(fake: FakeOllama, kind: str) -> None:
    # one piece every 0.2 s for ever: each gap is far below timeout_s, so only the deadline ends it
    fake.queue(Reply(text="tick tock", endless=True, interval_s=0.2))
    err = llm_error(ask_bounded(backend(kind, fake, deadline_s=1.5, reply_chars_per_token=10_000)))
    assert "did not finish within llm.deadline_s = 1.5 s" in str(err)
    assert "llm.deadline_s" in err.fix and not err.transient


@pytest.mark.parametrize("kind", KINDS)
def test_a_stream_that_never_ends_stops_at_the_reply_cap(fake: FakeOllama, kind: str) -> None:
    fake.queue(Reply(text="more and more words", endless=True))
    err = llm_error(ask_bounded(backend(kind, fake, reply_chars_per_token=4), max_tokens=50))
    assert "passed 200 characters without ending" in str(err)
    assert "llm.reply_chars_per_token" in str(err) and not err.transient
    wait_for(lambda: len(fake.sent_bytes) == 1)
    assert fake.sent_bytes and fake.sent_bytes[0] < 64 * 2**20  # the server was cut off, not drained


@pytest.mark.parametrize("kind", KINDS)
def test_a_flood_without_newlines_is_cut_off_by_bytes_not_buffered(fake: FakeOllama, kind: str) -> None:
    fake.queue(Reply(flood_bytes=300 * 2**20))
    peak_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    b = backend(kind, fake)
    err = llm_error(ask_bounded(b))
    assert "bytes for one reply" in str(err) and "a flood, not an answer" in str(err)
    peak_growth_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak_before) / 1024
    assert peak_growth_mb < 150  # a 300 MB line buffered whole would raise the peak by 300 MB or more
    wait_for(lambda: len(fake.sent_bytes) == 1)
    assert fake.sent_bytes and fake.sent_bytes[0] < 64 * 2**20


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("stream", [True, False])
def test_an_oversized_reply_is_refused(fake: FakeOllama, kind: str, stream: bool) -> None:
    fake.queue(Reply(text="word " * 1_000_000, ignore_limit=True))  # 5 MB, num_predict ignored
    err = llm_error(ask_bounded(backend(kind, fake, stream=stream), max_tokens=200))
    assert "llm.reply_chars_per_token" in str(err) and not err.transient


@pytest.mark.parametrize("kind", KINDS)
def test_a_stall_longer_than_the_deadline_ends_at_the_deadline(fake: FakeOllama, kind: str) -> None:
    fake.queue(Reply(stall=True))  # nothing at all; timeout_s (20 s) is longer than the deadline
    err = llm_error(ask_bounded(backend(kind, fake, deadline_s=1.0)))
    assert "did not finish within llm.deadline_s = 1 s" in str(err) and "last wait ended" in str(err)


@pytest.mark.parametrize("kind", KINDS)
def test_no_retry_starts_that_the_deadline_has_no_time_for(fake: FakeOllama, kind: str) -> None:
    fake.default = Reply(status=503, error="server busy")
    b = backend(kind, fake, deadline_s=1.0, retries=5)  # backoff 0.5, 1.0, ...: the second retry cannot fit
    err = llm_error(ask_bounded(b))
    assert "no time left to retry after" in str(err) and "503" in str(err)
    assert len(fake.chat_requests()) == 2


@pytest.mark.parametrize("kind", KINDS)
def test_a_well_behaved_reply_is_untouched_and_lone_surrogates_are_escaped(fake: FakeOllama, kind: str) -> None:
    fake.queue(Reply(text="def run(robot):\n    return 'ok \ud800 done'\n"))
    box = ask_bounded(backend(kind, fake), max_tokens=200)
    text = box["response"].text
    assert text == "def run(robot):\n    return 'ok \\ud800 done'\n"  # valid Unicode: writable anywhere
    text.encode("utf-8")


def test_the_limits_are_settings_with_checked_values() -> None:
    llm = LLMSettings()
    assert llm.deadline_s == 1200.0 and llm.reply_chars_per_token == 16
    for key, value, needle in (("deadline_s", 0.0, "llm.deadline_s: 0 must be more than 0 seconds"),
                               ("reply_chars_per_token", 0, "llm.reply_chars_per_token: 0 must be at least 1")):
        settings = Settings()
        setattr(settings.llm, key, value)
        with pytest.raises(ConfigError, match=needle):
            validate(settings)
