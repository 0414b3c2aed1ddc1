"""Limits on one LLM call, retries included: an overall deadline and a reply-size cap, enforced on the stream.

Shared by the Ollama and OpenAI-compatible backends. Why both limits: `llm.timeout_s` is only the longest gap
between bytes, so a server that trickles a token every few seconds, or streams without end, is bounded by neither
it nor the token limit.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from typing import Any, Callable, Iterator

sys.modules.setdefault("httpx._main", None)  # type: ignore[arg-type]  # keeps rich out: see transport.py

import httpx  # noqa: E402

from rvlab.agents.llm.base import LLMError  # noqa: E402
from rvlab.config import LLMSettings  # noqa: E402

DEADLINE_FIX = ("raise llm.deadline_s (e.g. RVLAB_LLM__DEADLINE_S=2400, or deadline_s under [llm] in rvlab.toml), "
                "use a faster model, or lower the role's max_tokens")
WIRE_BASE_BYTES = 1 << 20  # headers, envelopes and the final message of one reply, whatever its length
WIRE_BYTES_PER_TOKEN = 512  # an NDJSON/SSE envelope per streamed token, generously


class LimitHit(Exception):
    """Raised inside the stream when a call passes its deadline or size cap; carries the user's `LLMError`.

    Not an httpx, OS or value error, so no transport or client error handling catches it on the way out."""

    def __init__(self, error: LLMError) -> None:
        super().__init__(str(error))
        self.error = error


class CallLimits:
    """The limits of one `complete()` call, retries included.

    Why both: `llm.timeout_s` is only the longest gap between bytes, so a server that trickles a token every
    few seconds, or streams without end, is bounded by neither it nor `num_predict`. The deadline bounds the
    time (`llm.deadline_s`); the cap bounds the reply at `max_tokens x llm.reply_chars_per_token` characters
    (thinking included) and the bytes on the wire at about as much again plus an envelope per token, so
    memory and the run directory stay small whatever the server sends.
    """

    def __init__(self, llm: LLMSettings, max_tokens: int, where: str, *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self.deadline_s = float(llm.deadline_s)
        self.started = clock()
        self.deadline = self.started + self.deadline_s
        self.max_tokens = max(1, int(max_tokens))
        self.per_token = max(1, int(llm.reply_chars_per_token))
        self.max_chars = self.max_tokens * self.per_token
        self.max_bytes = WIRE_BASE_BYTES + 6 * self.max_chars + WIRE_BYTES_PER_TOKEN * self.max_tokens
        self.where = where
        self.attempts = 0
        self.chars = 0
        self.bytes = 0

    def begin_attempt(self) -> None:
        self.attempts += 1
        self.chars = self.bytes = 0

    def remaining(self) -> float:
        return self.deadline - self.clock()

    def expired(self) -> bool:
        return self.remaining() <= 0

    def check_time(self) -> None:
        if self.expired():
            raise LimitHit(self.deadline_error("the reply was still arriving"))

    def add_chars(self, n: int) -> None:
        self.chars += n
        if self.chars > self.max_chars:
            raise LimitHit(LLMError(
                f"the reply from {self.where} passed {self.max_chars:,} characters without ending "
                f"(max_tokens {self.max_tokens} x llm.reply_chars_per_token {self.per_token}): the server does "
                "not honour the token limit", "check the server; raise llm.reply_chars_per_token only if its "
                "tokens really are that long"))

    def add_bytes(self, n: int) -> None:
        self.bytes += n
        if self.bytes > self.max_bytes:
            raise LimitHit(LLMError(
                f"{self.where} sent more than {self.max_bytes:,} bytes for one reply (allowed for max_tokens "
                f"{self.max_tokens} and llm.reply_chars_per_token {self.per_token}): a flood, not an answer",
                "check that the server is a working model server (and the right host)"))

    def deadline_error(self, why: str) -> LLMError:
        tries = f"{self.attempts} attempts" if self.attempts != 1 else "1 attempt"
        return LLMError(f"the call to {self.where} did not finish within llm.deadline_s = {self.deadline_s:g} s "
                        f"({tries}; {why})", DEADLINE_FIX)


class _LimitedStream(httpx.SyncByteStream):
    """A response body that counts its bytes and watches the deadline as each chunk arrives."""

    def __init__(self, inner: Any, limits: CallLimits) -> None:
        self._inner = inner
        self._limits = limits

    def __iter__(self) -> Iterator[bytes]:
        for chunk in self._inner:
            self._limits.add_bytes(len(chunk))
            self._limits.check_time()
            yield chunk

    def close(self) -> None:
        close = getattr(self._inner, "close", None)
        if close is not None:
            close()


class LimitedTransport(httpx.BaseTransport):
    """An httpx transport that applies the current thread's `CallLimits` to every request it sends: no wait
    (connect, read, write) longer than the time left, and a body that stops at the byte cap and the deadline.

    Enforced under the client (Ollama's official one reads whole lines), so even one endless line without a
    newline is cut off after `max_bytes` instead of being buffered whole."""

    def __init__(self, inner: httpx.BaseTransport | None = None) -> None:
        self.inner = inner or httpx.HTTPTransport()
        self._local = threading.local()

    @contextlib.contextmanager
    def limits(self, limits: CallLimits) -> Iterator[CallLimits]:
        previous = getattr(self._local, "limits", None)
        self._local.limits = limits
        try:
            yield limits
        finally:
            self._local.limits = previous

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        limits: CallLimits | None = getattr(self._local, "limits", None)
        if limits is not None:
            limits.check_time()
            left = max(0.001, limits.remaining())
            timeout = dict(request.extensions.get("timeout") or {})
            for key in ("connect", "read", "write", "pool"):
                value = timeout.get(key)
                timeout[key] = left if value is None else min(float(value), left)
            request.extensions["timeout"] = timeout
        response = self.inner.handle_request(request)
        if limits is not None:
            response.stream = _LimitedStream(response.stream, limits)
        return response

    def close(self) -> None:
        self.inner.close()


def close_stream(stream: Any) -> None:
    """End a streaming response now (a generator left to the garbage collector keeps its connection open)."""
    close = getattr(stream, "close", None)
    if close is not None:
        with contextlib.suppress(Exception):
            close()


__all__ = ["CallLimits", "LimitHit", "LimitedTransport", "close_stream", "DEADLINE_FIX"]
