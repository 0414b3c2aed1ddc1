"""The default real backend: a local Ollama server through the official `ollama` Python client.

Why the official client rather than raw HTTP: it is what users run against, so our tests (against a fake
server speaking Ollama's API) exercise the same request building and error surfaces they will see.
Every failure becomes an `LLMError` whose `fix` names the remedy (`ollama serve`, `ollama pull MODEL`,
which setting to raise); transient failures (resets, 5xx, timeouts, empty output) are retried with
exponential backoff up to `llm.retries`.

What it shares with the OpenAI-compatible backend (retries, timeouts, token estimates, message conversion,
the wording of common failures) is in `transport`; the limits on one call are in `limits`, and what the
server says about its time in `timing`. Only the Ollama-specific helpers (`normalize_host`,
`keep_alive_value`) live here.
"""

from __future__ import annotations

import sys
import time
from typing import Any, Callable
from urllib.parse import urlsplit

sys.modules.setdefault("httpx._main", None)  # type: ignore[arg-type]  # keeps rich out: see transport.py

import httpx  # noqa: E402
import ollama  # noqa: E402
import pydantic  # noqa: E402

from rvlab.agents.llm.base import LLMError, LLMResponse, Message, TokenCallback, role_models_suffix  # noqa: E402
from rvlab.agents.llm.limits import CallLimits, LimitedTransport, LimitHit, close_stream  # noqa: E402
from rvlab.agents.llm.timing import from_ollama  # noqa: E402
from rvlab.agents.llm import transport  # noqa: E402
from rvlab.config import LLMSettings  # noqa: E402
from rvlab.textsafe import escape_surrogates  # noqa: E402


# ---- Ollama's own helpers ------------------------------------------------------------------------------------


def normalize_host(host: str) -> str:
    """A full URL with scheme and port, by Ollama's own rules: `host` or `host:port` without a scheme means
    http on 11434; an explicit `http://host` means port 80 and `https://host` 443 (as `ollama` reads it)."""
    host = (host or "").strip() or "127.0.0.1:11434"
    default_port = 11434
    if "://" not in host:
        host = "http://" + host
    elif host.startswith("https://"):
        default_port = 443
    elif host.startswith("http://"):
        default_port = 80
    parts = urlsplit(host)
    hostname = parts.hostname or "127.0.0.1"
    if ":" in hostname:
        hostname = f"[{hostname}]"
    return f"{parts.scheme}://{hostname}:{parts.port or default_port}{parts.path.rstrip('/')}"


def keep_alive_value(text: str) -> str | float | None:
    """`llm.ollama_keep_alive` as Ollama reads it: a number means seconds (a string of digits would be read as a
    duration without a unit and refused), anything else a Go duration; "" leaves it to the server."""
    text = (text or "").strip()
    if not text:
        return None
    try:
        return float(text) if "." in text else int(text)
    except ValueError:
        return text


# ---- the backend ---------------------------------------------------------------------------------------------


class OllamaBackend:
    """`complete()` against an Ollama server; streams by default so long generations never hit the
    read timeout while tokens are still arriving (the timeout then means "no data for N seconds").

    A transient failure after some tokens were streamed is retried from the start, so `on_token` then
    sees the answer begin again; the response's `extra["retried_errors"]` says so.

    Every call is bounded by `CallLimits` (`llm.deadline_s`, `llm.reply_chars_per_token`): checked on each
    streamed part here, and under the client by `LimitedTransport` (bytes, and waits capped at the time left)
    when this backend built the client itself. Lone surrogates in the reply (a JSON `\\udXXX` escape with no
    partner) are written as escapes, so the text is always valid Unicode for prompts, files and screens.
    """

    name = "ollama"

    def __init__(
        self,
        llm: LLMSettings,
        *,
        client: ollama.Client | None = None,
        stream: bool = True,
        backoff_s: float = 1.0,
        sleep: Callable[[float], None] = time.sleep,
        on_retry: transport.RetryCallback | None = None,
    ) -> None:
        self.llm = llm
        self.host = normalize_host(llm.ollama_host)
        self.transport: LimitedTransport | None = None
        if client is None:
            self.transport = LimitedTransport()
            client = ollama.Client(host=self.host, timeout=transport.http_timeout(llm.timeout_s), transport=self.transport)
        self.client = client
        self.stream = stream
        self.backoff_s = backoff_s
        self.sleep = sleep
        self.on_retry = on_retry
        self.keep_alive = keep_alive_value(llm.ollama_keep_alive)

    def describe(self) -> str:
        return f"ollama {self.llm.model}{role_models_suffix(self.llm)} at {self.host}"

    def list_models(self) -> list[str]:
        """Names of the pulled models (`ollama list`), for the lab's settings screen."""
        try:
            listing = self.client.list()
        except Exception as exc:  # mapped to a message naming the fix
            raise self._map_error(exc, "") from None
        return sorted(m.model for m in listing.models if m.model)

    def complete(
        self,
        role: str,
        messages: list[Message],
        *,
        temperature: float,
        max_tokens: int,
        model: str,
        json_schema: dict[str, Any] | None = None,
        on_token: TokenCallback | None = None,
    ) -> LLMResponse:
        model = model or self.llm.model
        msgs = transport.message_dicts(messages)
        options: dict[str, Any] = {"temperature": temperature, "num_predict": max_tokens}
        if self.llm.ollama_num_ctx > 0:
            options["num_ctx"] = self.llm.ollama_num_ctx
        stop = transport.role_stop(self.llm, role)
        if stop:
            options["stop"] = stop
        fmt = json_schema if (json_schema is not None and self.llm.structured_output) else None
        retried: list[str] = []
        started = time.monotonic()
        limits = CallLimits(self.llm, max_tokens, f"Ollama at {self.host}")
        with transport.limits_scope(self.transport, limits):
            (text, final, thinking, first_token_s), attempts = transport.call_with_retries(
                lambda: self._once(model, msgs, options, fmt, on_token, started, limits),
                retries=self.llm.retries, backoff_s=self.backoff_s, sleep=self.sleep, on_retry=self.on_retry,
                log=retried, limits=limits,
            )
        latency = time.monotonic() - started
        extra: dict[str, Any] = {"done_reason": final.done_reason, "attempts": attempts, "host": self.host,
                                 "structured": fmt is not None}
        if first_token_s is not None:
            extra["first_token_s"] = round(first_token_s, 4)
        if retried:
            extra["retried_errors"] = retried
        if thinking:
            extra["thinking_chars"] = len(thinking)
        if final.total_duration:
            extra["server_total_s"] = final.total_duration / 1e9
        extra["server_timing"] = from_ollama(final).to_dict()
        prompt_tokens, completion_tokens = final.prompt_eval_count, final.eval_count
        if prompt_tokens is None:
            prompt_tokens = transport.estimate_prompt_tokens(msgs)
            extra["prompt_tokens_estimated"] = "rough estimate: the server reported no prompt_eval_count"
        if completion_tokens is None:
            completion_tokens = transport.estimate_tokens(text)
            extra["completion_tokens_estimated"] = "rough estimate: the server reported no eval_count"
        if final.done_reason == "length":
            extra["truncated"] = f"output stopped at max_tokens={max_tokens}"
        return LLMResponse(text=text, prompt_tokens=prompt_tokens, completion_tokens=completion_tokens,
                           latency_s=latency, model=final.model or model, backend=self.name, extra=extra)

    # ---- one attempt ---------------------------------------------------------------------------------

    def _once(
        self,
        model: str,
        msgs: list[dict[str, str]],
        options: dict[str, Any],
        fmt: dict[str, Any] | None,
        on_token: TokenCallback | None,
        started: float,
        limits: CallLimits,
    ) -> tuple[str, ollama.ChatResponse, str, float | None]:
        pieces: list[str] = []
        thinking: list[str] = []
        final: ollama.ChatResponse | None = None
        first_token_s: float | None = None
        limits.begin_attempt()
        try:
            limits.check_time()
            if self.stream:
                stream = self.client.chat(model=model, messages=msgs, stream=True, options=options, format=fmt,
                                          keep_alive=self.keep_alive)
                try:
                    for part in stream:
                        piece = escape_surrogates(part.message.content or "")
                        thought = escape_surrogates(part.message.thinking or "")
                        limits.add_chars(len(piece) + len(thought))
                        if thought:
                            thinking.append(thought)
                        if piece:
                            if first_token_s is None:
                                first_token_s = time.monotonic() - started
                            pieces.append(piece)
                            if on_token is not None:
                                transport.deliver(on_token, piece)
                        if part.done:
                            final = part
                        limits.check_time()
                finally:
                    close_stream(stream)
            else:
                final = self.client.chat(model=model, messages=msgs, stream=False, options=options, format=fmt,
                                         keep_alive=self.keep_alive)
                pieces.append(escape_surrogates(final.message.content or ""))
                thinking.append(escape_surrogates(final.message.thinking or ""))
                limits.add_chars(len(pieces[0]) + len(thinking[0]))
                if on_token is not None and pieces[0]:
                    transport.deliver(on_token, pieces[0])
        except transport.CallbackFailed as failed:
            raise failed.original from None  # the consumer's own error (e.g. a cancel), not the server's
        except LimitHit as hit:
            raise hit.error from None
        except (ollama.ResponseError, httpx.HTTPError, OSError, ValueError, pydantic.ValidationError) as exc:
            if limits.expired():  # a wait cut short by the deadline: say so, not "sent nothing for N s"
                raise limits.deadline_error(f"the last wait ended: {_short(exc) or type(exc).__name__}") from None
            raise self._map_error(exc, model) from None
        if final is None:
            raise LLMError(f"Ollama at {self.host} ended the stream without its final message (done: true)",
                           "retry; if it persists, check the `ollama serve` log", transient=True)
        text = "".join(pieces)
        self._check_result(model, msgs, options, final, text, "".join(thinking))
        return text, final, "".join(thinking), first_token_s

    def _check_result(self, model: str, msgs: list[dict[str, str]], options: dict[str, Any],
                      final: ollama.ChatResponse, text: str, thinking: str) -> None:
        """Turn Ollama's silent failure modes into errors: it answers 200 even when the prompt was cut."""
        num_ctx = int(options.get("num_ctx") or 0)
        fix = (f"shorten the prompt (fewer retrieved skills: lower loop.top_k) or raise llm.ollama_num_ctx "
               f"(now {num_ctx or 'the server default'}) if {model} supports a longer context")
        prompt_count = final.prompt_eval_count or 0
        if final.done_reason == "length" and not text.strip() and not final.eval_count and not thinking:
            raise transport.overflow_error(self.host, f"{model} stopped ('length') before writing anything "
                                 f"(prompt_eval_count={prompt_count})", fix)
        if num_ctx and prompt_count >= num_ctx:
            raise transport.overflow_error(self.host, f"prompt_eval_count={prompt_count} reached num_ctx={num_ctx}", fix)
        # Ollama truncates an over-long prompt to about half the window and answers 200; a conservative
        # estimate (5 characters a token) above the window with a smaller count means the prompt was cut.
        conservative = sum(len(m["content"]) for m in msgs) // 5
        if num_ctx and conservative > num_ctx and prompt_count < conservative:
            raise transport.overflow_error(self.host, f"the prompt is at least ~{conservative} tokens but num_ctx={num_ctx}; "
                                 f"Ollama kept only {prompt_count}", fix)
        if not text.strip():
            if thinking:
                raise LLMError(f"{model} spent its whole budget thinking ({len(thinking)} characters) and wrote no "
                               f"answer", "raise the role's max_tokens (llm.roles.<role>.max_tokens) or use a "
                               "non-thinking model", transient=False)
            raise LLMError(f"{model} returned empty output (done_reason={final.done_reason!r}, "
                           f"eval_count={final.eval_count})",
                           "retry; if it persists try another model (or llm.structured_output = false)",
                           transient=True)

    def _map_error(self, exc: BaseException, model: str) -> LLMError:
        """One place that knows what each client/server failure means for the user."""
        host = self.host
        if isinstance(exc, ollama.ResponseError):
            status, detail = exc.status_code, str(exc.error)
            if status == 404 and "not found" in detail.lower():
                name = model or "MODEL"
                return LLMError(f"model {name!r} is not available on Ollama at {host} ({detail})",
                                f"`ollama pull {name}` (or pick a pulled model: `ollama list`)")
            if transport.looks_like_context_overflow(detail):
                return transport.overflow_error(host, detail, "shorten the prompt (lower loop.top_k) or raise "
                                      "llm.ollama_num_ctx if the model supports a longer context")
            if transport.transient_status(status):
                return LLMError(f"Ollama at {host} failed with status {status}: {detail}",
                                "retry; if it persists, read the `ollama serve` log (out of memory?)", transient=True)
            if status == -1:  # an {"error": ...} line inside a stream: the runner failed mid-generation
                return LLMError(f"Ollama at {host} reported an error mid-stream: {detail}",
                                "retry; if it persists, read the `ollama serve` log", transient=True)
            return LLMError(f"Ollama at {host} rejected the request (status {status}): {detail}",
                            "check the model name and llm settings")
        if isinstance(exc, httpx.TimeoutException):
            return transport.timeout_error(f"Ollama at {host}", self.llm.timeout_s, exc)
        if isinstance(exc, httpx.ConnectError) or (type(exc) is ConnectionError):
            return LLMError(f"cannot reach Ollama at {host}",
                            "start it with `ollama serve` (or set OLLAMA_HOST / llm.ollama_host to where it runs)")
        if isinstance(exc, (httpx.TransportError, ConnectionError)):
            return LLMError(f"the connection to Ollama at {host} broke: {exc or type(exc).__name__}",
                            "retry; if it persists, read the `ollama serve` log", transient=True)
        if isinstance(exc, (ValueError, pydantic.ValidationError)):  # json.JSONDecodeError is a ValueError
            return LLMError(f"Ollama at {host} sent a malformed response (not Ollama's chat format): "
                            f"{_short(exc)}", "check that llm.ollama_host points at an Ollama server "
                            "(not a proxy or another service)")
        return LLMError(f"Ollama request to {host} failed: {type(exc).__name__}: {_short(exc)}",
                        "check the `ollama serve` log")


def _short(exc: BaseException, limit: int = 200) -> str:
    text = str(exc).replace("\n", " ")
    return text if len(text) <= limit else text[:limit] + "..."


__all__ = ["OllamaBackend", "normalize_host", "keep_alive_value"]
