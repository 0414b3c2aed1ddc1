"""Any OpenAI-compatible chat endpoint (llama.cpp server, vLLM, LM Studio, Ollama's /v1) over httpx.

Plain httpx rather than the `openai` package: one small request shape, no extra dependency, and the
same retry policy, timeouts and token estimates as the Ollama backend (both use `transport`). Token counts
come from the server's `usage` (requested in streams with `stream_options.include_usage`); a server that sends
none gets a rough estimate that is marked as such in `extra`, never passed off as a count. The cached part of the prompt
(`usage.prompt_tokens_details.cached_tokens`) and llama.cpp's `timings` go into `extra["server_timing"]`.

Servers differ in which optional request fields they accept: if one rejects `stream_options`,
`response_format` or `stop` with a 400 naming it, the field is dropped for this and later requests (noted in
`extra["dropped_fields"]`) instead of failing the run.

Every call is bounded like the Ollama backend's (`CallLimits`: `llm.deadline_s` overall, a reply cap of
`max_tokens x llm.reply_chars_per_token` characters, bytes and waits checked under httpx by `LimitedTransport`).
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any, Callable

sys.modules.setdefault("httpx._main", None)  # type: ignore[arg-type]  # keeps rich out: see transport.py

import httpx  # noqa: E402

from rvlab.agents.llm.base import LLMError, LLMResponse, Message, TokenCallback, role_models_suffix  # noqa: E402
from rvlab.agents.llm.limits import CallLimits, LimitedTransport, LimitHit, close_stream  # noqa: E402
from rvlab.agents.llm.timing import from_openai  # noqa: E402
from rvlab.agents.llm import transport  # noqa: E402
from rvlab.config import LLMSettings  # noqa: E402
from rvlab.textsafe import escape_surrogates  # noqa: E402

OPTIONAL_FIELDS = ("stream_options", "response_format", "stop")
Reply = tuple[str, dict[str, Any] | None, str | None, str, dict[str, Any] | None]
"""(text, usage, finish_reason, served model, llama.cpp timings) of one attempt."""
ESTIMATE_NOTE = "rough estimate (about 4 characters a token): the server sent no usage"


class _Rejected(Exception):
    """A 400/422 naming an optional request field: retry at once without it."""

    def __init__(self, field: str) -> None:
        super().__init__(field)
        self.field = field


class OpenAIBackend:
    """`complete()` against `POST {llm.openai_base_url}/chat/completions`."""

    name = "openai"

    def __init__(
        self,
        llm: LLMSettings,
        *,
        http: httpx.Client | None = None,
        stream: bool = True,
        backoff_s: float = 1.0,
        sleep: Callable[[float], None] = time.sleep,
        on_retry: transport.RetryCallback | None = None,
    ) -> None:
        self.llm = llm
        self.base_url = llm.openai_base_url.rstrip("/")
        headers = {"Authorization": f"Bearer {llm.openai_api_key}"} if llm.openai_api_key else {}
        self.transport: LimitedTransport | None = None
        if http is None:
            self.transport = LimitedTransport()
            http = httpx.Client(base_url=self.base_url, timeout=transport.http_timeout(llm.timeout_s), headers=headers,
                                transport=self.transport)
        self.http = http
        self.stream = stream
        self.backoff_s = backoff_s
        self.sleep = sleep
        self.on_retry = on_retry
        self.unsupported: set[str] = set()  # optional fields this server rejected

    def describe(self) -> str:
        return f"openai-compatible {self.llm.model}{role_models_suffix(self.llm)} at {self.base_url}"

    def list_models(self) -> list[str]:
        """Model ids from `GET /models`."""
        try:
            r = self.http.get("/models")
        except httpx.HTTPError as exc:
            raise self._map_transport(exc) from None
        if r.status_code >= 400:
            raise self._map_status(r.status_code, r.text, "")
        try:
            return sorted(str(m["id"]) for m in r.json().get("data", []))
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise self._malformed(exc) from None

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
        body: dict[str, Any] = {"model": model, "messages": msgs, "temperature": temperature,
                                "max_tokens": max_tokens, "stream": self.stream}
        if self.stream:
            body["stream_options"] = {"include_usage": True}
        stop = transport.role_stop(self.llm, role)
        if stop:
            body["stop"] = stop[:4]  # OpenAI's API takes at most 4
        if json_schema is not None and self.llm.structured_output:
            body["response_format"] = {"type": "json_schema",
                                       "json_schema": {"name": f"rvlab_{role}", "schema": json_schema}}
        dropped: list[str] = []
        retried: list[str] = []
        started = time.monotonic()
        limits = CallLimits(self.llm, max_tokens, f"the server at {self.base_url}")

        def attempt() -> Reply:
            while True:
                payload = {k: v for k, v in body.items() if k not in self.unsupported}
                try:
                    return self._once(payload, model, on_token, limits)
                except _Rejected as rej:
                    self.unsupported.add(rej.field)
                    dropped.append(rej.field)

        with transport.limits_scope(self.transport, limits):
            (text, usage, finish, served_model, timings), attempts = transport.call_with_retries(
                attempt, retries=self.llm.retries, backoff_s=self.backoff_s, sleep=self.sleep,
                on_retry=self.on_retry, log=retried, limits=limits)
        latency = time.monotonic() - started
        extra: dict[str, Any] = {"finish_reason": finish, "attempts": attempts, "base_url": self.base_url,
                                 "structured": "response_format" in body and "response_format" not in self.unsupported}
        if dropped:
            extra["dropped_fields"] = dropped
        if retried:
            extra["retried_errors"] = retried
        if finish == "length":
            extra["truncated"] = f"output stopped at max_tokens={max_tokens}"
        if usage and isinstance(usage.get("prompt_tokens"), int) and isinstance(usage.get("completion_tokens"), int):
            prompt_tokens, completion_tokens = usage["prompt_tokens"], usage["completion_tokens"]
        else:
            prompt_tokens, completion_tokens = transport.estimate_prompt_tokens(msgs), transport.estimate_tokens(text)
            extra["usage_estimated"] = ESTIMATE_NOTE
        extra["server_timing"] = from_openai(usage, timings).to_dict()
        return LLMResponse(text=text, prompt_tokens=prompt_tokens, completion_tokens=completion_tokens,
                           latency_s=latency, model=served_model or model, backend=self.name, extra=extra)

    # ---- one attempt ---------------------------------------------------------------------------------

    def _once(self, payload: dict[str, Any], model: str, on_token: TokenCallback | None,
              limits: CallLimits) -> Reply:
        limits.begin_attempt()
        try:
            limits.check_time()
            if payload["stream"]:
                with self.http.stream("POST", "/chat/completions", json=payload) as r:
                    if r.status_code >= 400:
                        r.read()
                        self._raise_status(r.status_code, r.text, model, payload)
                    lines = r.iter_lines()
                    try:
                        text, usage, finish, served, timings = self._read_sse(lines, on_token, limits)
                    finally:
                        close_stream(lines)
            else:
                r = self.http.post("/chat/completions", json=payload)
                if r.status_code >= 400:
                    self._raise_status(r.status_code, r.text, model, payload)
                text, usage, finish, served, timings = self._read_json(r, on_token, limits)
        except transport.CallbackFailed as failed:
            raise failed.original from None
        except LimitHit as hit:
            raise hit.error from None
        except httpx.HTTPError as exc:
            if limits.expired():  # a wait cut short by the deadline: say so, not "sent nothing for N s"
                raise limits.deadline_error(f"the last wait ended: {type(exc).__name__}") from None
            raise self._map_transport(exc) from None
        if finish == "length" and not text.strip():
            raise transport.overflow_error(self.base_url, f"{model} stopped ('length') before writing anything",
                                 self._overflow_fix())
        if not text.strip():
            raise LLMError(f"{model} at {self.base_url} returned empty output (finish_reason={finish!r})",
                           "retry; if it persists try another model (or llm.structured_output = false)",
                           transient=True)
        return text, usage, finish, served, timings

    def _read_sse(self, lines: Any, on_token: TokenCallback | None, limits: CallLimits | None = None) -> Reply:
        pieces: list[str] = []
        usage: dict[str, Any] | None = None
        timings: dict[str, Any] | None = None
        finish: str | None = None
        served = ""
        done = False
        for line in lines:
            if limits is not None:
                limits.check_time()
            if not line or line.startswith(":") or not line.startswith("data:"):
                continue  # blank separators, SSE comments (keep-alives), event/id fields
            data = line[5:].strip()
            if data == "[DONE]":
                done = True
                break
            try:
                chunk = json.loads(data)
            except ValueError as exc:
                raise self._malformed(exc) from None
            if not isinstance(chunk, dict):
                raise self._malformed(ValueError(f"event is not an object: {data[:80]}"))
            if chunk.get("error"):
                raise self._error_event(chunk["error"])
            served = chunk.get("model") or served
            if chunk.get("usage"):
                usage = chunk["usage"]
            if isinstance(chunk.get("timings"), dict):  # llama.cpp: on the last chunk
                timings = chunk["timings"]
            for choice in chunk.get("choices") or []:
                piece = escape_surrogates(str((choice.get("delta") or {}).get("content") or ""))
                if limits is not None:
                    limits.add_chars(len(piece))
                if piece:
                    pieces.append(piece)
                    if on_token is not None:
                        transport.deliver(on_token, piece)
                finish = choice.get("finish_reason") or finish
        if not done and finish is None:
            raise LLMError(f"the stream from {self.base_url} ended early (no finish_reason, no [DONE])",
                           "retry; if it persists, check the server's log", transient=True)
        return "".join(pieces), usage, finish, served, timings

    def _read_json(self, r: httpx.Response, on_token: TokenCallback | None, limits: CallLimits | None = None
                   ) -> Reply:
        try:
            data = r.json()
            choice = data["choices"][0]
            text = escape_surrogates(str((choice.get("message") or {}).get("content") or ""))
        except (ValueError, KeyError, IndexError, TypeError, AttributeError) as exc:
            raise self._malformed(exc) from None
        if limits is not None:
            limits.add_chars(len(text))
        if text and on_token is not None:
            transport.deliver(on_token, text)
        timings = data.get("timings") if isinstance(data.get("timings"), dict) else None
        return text, data.get("usage"), choice.get("finish_reason"), data.get("model") or "", timings

    # ---- errors ------------------------------------------------------------------------------------------

    def _overflow_fix(self) -> str:
        return ("shorten the prompt (lower loop.top_k), lower the role's max_tokens, or start the server with a "
                "larger context (e.g. llama-server -c 8192, vLLM --max-model-len)")

    def _raise_status(self, status: int, body: str, model: str, payload: dict[str, Any]) -> None:
        if status in (400, 422):
            for field in OPTIONAL_FIELDS:
                if field in payload and field in body:
                    raise _Rejected(field)
        raise self._map_status(status, body, model)

    def _map_status(self, status: int, body: str, model: str) -> LLMError:
        detail = _error_text(body)
        where = self.base_url
        if status in (401, 403):
            return LLMError(f"the server at {where} refused the API key (status {status}): {detail}",
                            "set llm.openai_api_key (or OPENAI_API_KEY) to a key the server accepts")
        if status == 404:
            if "model" in detail.lower():
                return LLMError(f"model {model!r} is not available at {where}: {detail}",
                                f"set llm.model to one the server lists (GET {where}/models)")
            return LLMError(f"{where}/chat/completions does not exist (status 404): {detail}",
                            "llm.openai_base_url usually ends in /v1 (e.g. http://127.0.0.1:8080/v1)")
        if transport.looks_like_context_overflow(detail):
            return transport.overflow_error(where, detail, self._overflow_fix())
        if transport.transient_status(status):
            return LLMError(f"the server at {where} failed with status {status}: {detail}",
                            "retry; if it persists, check the server's log", transient=True)
        return LLMError(f"the server at {where} rejected the request (status {status}): {detail}",
                        "check llm.model and the server's supported options")

    def _error_event(self, err: Any) -> LLMError:
        detail = err.get("message", str(err)) if isinstance(err, dict) else str(err)
        if transport.looks_like_context_overflow(detail):
            return transport.overflow_error(self.base_url, detail, self._overflow_fix())
        return LLMError(f"the server at {self.base_url} reported an error mid-stream: {detail}",
                        "retry; if it persists, check the server's log", transient=True)

    def _map_transport(self, exc: httpx.HTTPError) -> LLMError:
        where = self.base_url
        if isinstance(exc, httpx.TimeoutException):
            return transport.timeout_error(f"the server at {where}", self.llm.timeout_s, exc)
        if isinstance(exc, httpx.ConnectError):
            return LLMError(f"cannot reach the OpenAI-compatible server at {where}",
                            "start it (llama-server, vLLM, LM Studio, `ollama serve`) or set llm.openai_base_url")
        if isinstance(exc, httpx.TransportError):
            return LLMError(f"the connection to {where} broke: {exc or type(exc).__name__}",
                            "retry; if it persists, check the server's log", transient=True)
        return LLMError(f"request to {where} failed: {type(exc).__name__}: {exc}", "check llm.openai_base_url")

    def _malformed(self, exc: BaseException) -> LLMError:
        text = str(exc).replace("\n", " ")[:200]
        return LLMError(f"the server at {self.base_url} sent a malformed response (not the OpenAI chat "
                        f"format): {text}", "check that llm.openai_base_url points at an OpenAI-compatible "
                        "chat endpoint")


def _error_text(body: str) -> str:
    """The `error.message` of an OpenAI-style (or Ollama-style) error body, else the raw text (shortened)."""
    try:
        data = json.loads(body)
    except ValueError:
        return body.strip()[:300]
    err = data.get("error") if isinstance(data, dict) else None
    if isinstance(err, dict):
        return str(err.get("message") or err)
    if err:
        return str(err)
    if isinstance(data, dict) and data.get("detail"):  # vLLM/FastAPI validation errors
        return str(data["detail"])[:300]
    return body.strip()[:300]


__all__ = ["OpenAIBackend"]
