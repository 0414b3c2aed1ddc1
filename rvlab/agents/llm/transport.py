"""What the HTTP backends share about talking to a model server: retries, timeouts, token accounting and the
classification of failures. The Ollama backend (`ollama_backend`) and the OpenAI-compatible one
(`openai_backend`) both import from here, and so does the recorder (`replay`) for message conversion.

Why one module: the two backends must retry the same failures the same way (transient `LLMError`s, exponential
backoff, no retry the call's deadline leaves no time for), word the same failures the same way (a timeout, a
context overflow) and estimate missing token counts the same way, so that a run's record and the user's
messages do not depend on which server answered. These helpers used to live in `ollama_backend`, which made the
OpenAI backend import the Ollama client to reach them; each backend keeps only what is its server's own (request
shape, response parsing, the meaning of its status codes).

Neighbours: the limits on one call (deadline, reply cap, `LimitedTransport`) are in `limits`, and what a
server says about its time in `timing`.
"""

from __future__ import annotations

import contextlib
import re
import sys
import time
from typing import Any, Callable, ContextManager, Iterable, Mapping, TypeVar

# httpx imports its command-line client (and with it rich, click and pygments) whenever those happen to be
# installed, as they are here for the TUI; the core must not load rich. Marking the CLI module absent makes
# httpx fall back to its stub `main` (only the `httpx` console script, a separate process, would use it).
sys.modules.setdefault("httpx._main", None)  # type: ignore[arg-type]

import httpx  # noqa: E402

from rvlab.agents.llm.base import LLMError, Message, TokenCallback  # noqa: E402
from rvlab.agents.llm.limits import CallLimits, LimitedTransport  # noqa: E402
from rvlab.config import LLMSettings  # noqa: E402
from rvlab.textsafe import escape_surrogates  # noqa: E402

T = TypeVar("T")
RetryCallback = Callable[[int, LLMError, float], None]  # (attempt number, error, seconds until retry)

CHARS_PER_TOKEN = 4  # rough, for estimates that are always marked as such
_CONTEXT_WORDS = re.compile(
    r"context.{0,20}(length|window|size)|maximum context|context_length_exceeded|too many tokens|prompt is too long",
    re.IGNORECASE,
)
TIMEOUT_FIX = ("raise llm.timeout_s (e.g. RVLAB_LLM__TIMEOUT_S=600, or timeout_s under [llm] in rvlab.toml), "
               "use a smaller model, or lower the role's max_tokens")


# ---- requests ------------------------------------------------------------------------------------------------


def message_dicts(messages: Iterable[Message | Mapping[str, Any]]) -> list[dict[str, str]]:
    """Plain `{role, content}` dicts; accepts `Message` or mappings so recordings can be fed back in.

    Lone surrogates (say, from a JSON task file's description) are written as escapes: httpx encodes request
    bodies as UTF-8, which cannot hold them, and would fail the request with a misleading error."""
    out = []
    for m in messages:
        if isinstance(m, Message):
            out.append({"role": m.role, "content": escape_surrogates(m.content)})
        else:
            out.append({"role": str(m["role"]), "content": escape_surrogates(str(m["content"]))})
    return out


def role_stop(llm: LLMSettings, role: str) -> list[str]:
    """The role's stop sequences (`llm.roles.<role>.stop`); none for a role the settings do not know."""
    settings = llm.roles.get(role)
    return [s for s in settings.stop if s] if settings is not None else []


# ---- timeouts ------------------------------------------------------------------------------------------------


def http_timeout(timeout_s: float) -> httpx.Timeout:
    """`llm.timeout_s` bounds every wait for data; connecting gets at most 10 s so an unreachable host fails fast."""
    return httpx.Timeout(timeout_s, connect=min(timeout_s, 10.0))


def limits_scope(transport: LimitedTransport | None, limits: CallLimits) -> ContextManager[Any]:
    """The call's limits applied under the client, when the backend built the client (and so its transport)."""
    return transport.limits(limits) if transport is not None else contextlib.nullcontext()


# ---- token accounting ----------------------------------------------------------------------------------------


def estimate_tokens(text: str) -> int:
    return (len(text) + CHARS_PER_TOKEN - 1) // CHARS_PER_TOKEN


def estimate_prompt_tokens(messages: list[dict[str, str]]) -> int:
    """About 4 characters a token plus a few per message for the chat template."""
    return sum(estimate_tokens(m["content"]) for m in messages) + 4 * len(messages)


# ---- error classification ------------------------------------------------------------------------------------


def looks_like_context_overflow(text: str) -> bool:
    return bool(_CONTEXT_WORDS.search(text))


def overflow_error(where: str, detail: str, fix: str) -> LLMError:
    return LLMError(f"the prompt does not fit the model's context window at {where}: {detail}", fix)


def transient_status(status: int) -> bool:
    """An HTTP status worth retrying: the server failed (5xx), timed out waiting (408) or is busy (429)."""
    return status >= 500 or status in (408, 429)


def timeout_error(who: str, timeout_s: float, exc: BaseException) -> LLMError:
    """No data for `llm.timeout_s` (httpx's read timeout between bytes): transient, and the fix says what to raise."""
    return LLMError(f"{who} sent nothing for {timeout_s:g} s (llm.timeout_s; {type(exc).__name__})", TIMEOUT_FIX,
                    transient=True)


def strip_fix(err: LLMError) -> str:
    """The message of an `LLMError` without the ' (fix: ...)' suffix the base class appends."""
    text = str(err.args[0]) if err.args else ""
    suffix = f" (fix: {err.fix})"
    return text[: -len(suffix)] if err.fix and text.endswith(suffix) else text


# ---- retries -------------------------------------------------------------------------------------------------


def call_with_retries(
    fn: Callable[[], T],
    *,
    retries: int,
    backoff_s: float,
    sleep: Callable[[float], None] = time.sleep,
    on_retry: RetryCallback | None = None,
    log: list[str] | None = None,
    limits: CallLimits | None = None,
) -> tuple[T, int]:
    """Run `fn`, retrying transient `LLMError`s with exponential backoff; returns (result, attempts used).

    Non-transient errors surface at once: a missing model or a server that is down will not fix
    itself in a second, and the user should see the fix immediately. With `limits`, no retry starts
    that the call's deadline leaves no time for.
    """
    attempt = 1
    while True:
        try:
            return fn(), attempt
        except LLMError as err:
            if not err.transient or attempt > retries:
                if attempt > 1:
                    raise LLMError(f"{strip_fix(err)} (gave up after {attempt} attempts)", err.fix,
                                   err.transient) from err
                raise
            delay = backoff_s * (2 ** (attempt - 1))
            if limits is not None and limits.remaining() <= delay:
                raise limits.deadline_error(f"no time left to retry after: {strip_fix(err)}") from err
            if log is not None:
                log.append(strip_fix(err))
            if on_retry is not None:
                on_retry(attempt, err, delay)
            sleep(delay)
            attempt += 1


# ---- streamed tokens -----------------------------------------------------------------------------------------


class CallbackFailed(Exception):
    """Carries an exception raised by an `on_token` callback past the transport error mapping."""

    def __init__(self, original: Exception) -> None:
        super().__init__(str(original))
        self.original = original


def deliver(on_token: TokenCallback, piece: str) -> None:
    try:
        on_token(piece)
    except Exception as exc:
        raise CallbackFailed(exc) from exc


__all__ = [
    "TIMEOUT_FIX", "CHARS_PER_TOKEN", "RetryCallback", "CallbackFailed", "call_with_retries", "deliver",
    "estimate_prompt_tokens", "estimate_tokens", "http_timeout", "limits_scope", "looks_like_context_overflow",
    "message_dicts", "overflow_error", "role_stop", "strip_fix", "timeout_error", "transient_status",
]
