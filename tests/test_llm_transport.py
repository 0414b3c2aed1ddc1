"""The transport helpers both HTTP backends share (rvlab.agents.llm.transport): one retry policy, one wording."""

from __future__ import annotations

import subprocess
from pathlib import Path
import sys

import httpx
import pytest

from rvlab.agents.llm import ollama_backend, openai_backend, transport
from rvlab.agents.llm.base import LLMError
from rvlab.agents.llm.limits import CallLimits
from rvlab.config import LLMSettings


def test_both_backends_use_the_shared_helpers() -> None:
    for name in ("call_with_retries", "deliver", "CallbackFailed", "message_dicts", "estimate_tokens",
                 "estimate_prompt_tokens", "http_timeout", "overflow_error", "looks_like_context_overflow",
                 "role_stop", "timeout_error", "transient_status", "limits_scope"):
        assert callable(getattr(transport, name)), name
        for backend in (ollama_backend, openai_backend):
            assert backend.transport is transport  # the module, not a copy of its helpers
            assert f"transport.{name}" in Path(backend.__file__).read_text(), (backend.__name__, name)
            assert not hasattr(backend, name), (backend.__name__, name)  # no local redefinition either


def test_openai_backend_and_replay_do_not_load_the_ollama_client() -> None:
    code = ("import sys, rvlab.agents.llm.openai_backend, rvlab.agents.llm.replay\n"
            "print(sorted(k for k in sys.modules if k.split('.')[0] in ('ollama', 'rich', 'textual')"
            " or k == 'rvlab.agents.llm.ollama_backend'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_retries_transient_errors_with_backoff_and_gives_up_with_the_count() -> None:
    calls, sleeps, log, seen = [], [], [], []

    def fail() -> str:
        calls.append(1)
        raise LLMError("busy", "wait", transient=True)

    with pytest.raises(LLMError) as info:
        transport.call_with_retries(fail, retries=2, backoff_s=1.0, sleep=sleeps.append, log=log,
                                    on_retry=lambda n, err, d: seen.append((n, d)))
    assert len(calls) == 3 and sleeps == [1.0, 2.0] and log == ["busy", "busy"] and seen == [(1, 1.0), (2, 2.0)]
    assert str(info.value) == "busy (gave up after 3 attempts) (fix: wait)" and info.value.transient


def test_a_permanent_error_surfaces_at_once_unchanged() -> None:
    err = LLMError("no such model", "pull it")

    def fail() -> str:
        raise err

    with pytest.raises(LLMError) as info:
        transport.call_with_retries(fail, retries=5, backoff_s=1.0, sleep=lambda _s: None)
    assert info.value is err


def test_no_retry_starts_that_the_deadline_leaves_no_time_for() -> None:
    llm = LLMSettings(deadline_s=0.5)
    limits = CallLimits(llm, 10, "the server")

    def fail() -> str:
        raise LLMError("reset", "retry", transient=True)

    with pytest.raises(LLMError, match=r"no time left to retry after: reset"):
        transport.call_with_retries(fail, retries=3, backoff_s=1.0, sleep=lambda _s: None, limits=limits)


def test_success_reports_the_attempts_used() -> None:
    answers = iter([LLMError("x", transient=True), "ok"])

    def once() -> str:
        a = next(answers)
        if isinstance(a, Exception):
            raise a
        return a

    assert transport.call_with_retries(once, retries=2, backoff_s=0.0, sleep=lambda _s: None) == ("ok", 2)


def test_error_wording_and_classification() -> None:
    err = transport.timeout_error("the server at http://h/v1", 300.0, httpx.ReadTimeout("slow"))
    assert str(err) == (f"the server at http://h/v1 sent nothing for 300 s (llm.timeout_s; ReadTimeout) "
                        f"(fix: {transport.TIMEOUT_FIX})") and err.transient
    assert [s for s in (400, 404, 408, 422, 429, 500, 503) if transport.transient_status(s)] == [408, 429, 500, 503]
    assert transport.looks_like_context_overflow("This model's maximum context length is 4096 tokens")
    assert not transport.looks_like_context_overflow("model not found")
    assert transport.strip_fix(LLMError("a", "b")) == "a" and transport.strip_fix(LLMError("a")) == "a"


def test_token_estimates_and_messages() -> None:
    assert transport.estimate_tokens("") == 0 and transport.estimate_tokens("abcde") == 2
    msgs = transport.message_dicts([{"role": "user", "content": "abcd\udc80"}])
    assert msgs == [{"role": "user", "content": "abcd\\udc80"}]
    assert transport.estimate_prompt_tokens(msgs) == transport.estimate_tokens(msgs[0]["content"]) + 4
    assert transport.role_stop(LLMSettings(), "nobody") == []
