"""A fake Ollama server on loopback, so the real `ollama` client and our httpx code run without a model.

It speaks the parts of Ollama's HTTP API that rvlab uses, with Ollama's real shapes and error bodies:
`POST /api/chat` (NDJSON stream over chunked transfer, or one JSON object), `GET /api/tags`,
`GET /api/version`, `POST /api/show`, and Ollama's OpenAI-compatible `POST /v1/chat/completions`
(SSE stream or one JSON object) and `GET /v1/models`. Replies are scripted with `Reply` objects queued
in order; when the queue is empty a default reply answers. Error modes: unknown model (404 with the
real body), any status with an error body, a stall (for client timeouts), a dropped connection
mid-stream, a mid-stream `{"error": ...}` line, malformed output, and Ollama's silent prompt truncation
when a prompt exceeds `num_ctx`. Misbehaving servers (for the limits on every call): a trickle (`interval_s`
between pieces), a stream that never ends (`endless`), a reply that ignores the token limit (`ignore_limit`)
and a flood of one line without a newline (`flood_bytes`); `sent_bytes` records what each chat reply wrote.
Timing as the servers report it: Ollama's durations in nanoseconds (`ollama_timing` overrides or, with None,
drops a field, as a proxy that sends only some of them does), the OpenAI API's cached-token count
(`cached_tokens`) and llama.cpp's `timings` object (`llama_timings`). Stop sequences in a request end the reply
before the first one, as real servers do (the stop text itself is left out).

Bounded on purpose: binds 127.0.0.1 on an ephemeral port only, refuses bodies over 1 MB, stalls end
when the server closes (or after `stall_max_s`), and all threads are daemons.
"""

from __future__ import annotations

import json
import re
import socket
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

MAX_BODY = 1_000_000
DEFAULT_MODEL = "qwen2.5-coder:1.5b"


@dataclass
class Reply:
    """One scripted answer to the next chat request (either API)."""

    text: str = "ok"
    chunks: list[str] | None = None  # stream pieces; default: `text` split into word-sized tokens
    prompt_eval_count: int | None = None  # default: estimated from the messages (and truncation)
    eval_count: int | None = None  # default: number of pieces sent
    done_reason: str = "stop"
    status: int = 200  # != 200: answer with `error` in the API's error body, nothing else
    error: str = "internal error"
    stall: bool = False  # send nothing until the server closes (or `stall_max_s`): client timeouts
    drop_after: int | None = None  # close the connection after this many pieces (stream only)
    mid_stream_error: str | None = None  # after the pieces, an `{"error": ...}` line (Ollama stream)
    malformed: bool = False  # garbage instead of JSON (after the first piece when streaming)
    usage: bool = True  # OpenAI API: include the `usage` object
    thinking: str = ""  # Ollama: a thinking model's `message.thinking`
    interval_s: float = 0.0  # pause before every piece (a trickle)
    endless: bool = False  # after the pieces, keep sending them again and never say done
    ignore_limit: bool = False  # send every piece whatever num_predict / max_tokens ask for
    flood_bytes: int = 0  # instead of the reply: one line of this many bytes without a newline, then the end
    ollama_timing: dict[str, int | None] | None = None  # Ollama: override durations (ns); None drops the field
    cached_tokens: int | None = None  # OpenAI API: usage.prompt_tokens_details.cached_tokens (and llama.cpp cache_n)
    llama_timings: bool = False  # OpenAI API: llama.cpp's `timings` object on the last chunk / the reply
    prompt_ms: float = 120.0  # llama.cpp timings: prompt evaluation time
    predicted_ms: float = 340.0  # llama.cpp timings: generation time


OLLAMA_TIMING = {"total_duration": 5_000_000, "load_duration": 1_000_000, "prompt_eval_duration": 1_000_000,
                 "eval_duration": 3_000_000}


def _pieces(text: str) -> list[str]:
    return re.findall(r"\s*\S+\s*|\s+", text) if text else []


def _cut_at_stop(pieces: list[str], stop: Any) -> tuple[list[str], bool]:
    """The reply up to the first stop sequence (left out), re-split into pieces; True when one was found."""
    stops = [stop] if isinstance(stop, str) else [s for s in (stop or []) if isinstance(s, str) and s]
    text = "".join(pieces)
    at = min((i for i in (text.find(s) for s in stops) if i >= 0), default=-1)
    return (_pieces(text[:at]), True) if at >= 0 else (pieces, False)


def estimate_prompt_tokens(messages: list[dict[str, Any]]) -> int:
    """The fake's tokenizer: about 4 characters a token plus a few per message (like a chat template)."""
    return sum(len(str(m.get("content", ""))) for m in messages) // 4 + 4 * len(messages)


@dataclass
class Received:
    method: str
    path: str
    body: dict[str, Any] = field(default_factory=dict)
    headers: dict[str, str] = field(default_factory=dict)


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    block_on_close = False

    def handle_error(self, request: Any, client_address: Any) -> None:
        """Clients dropping connections (timeouts, closed pools) are expected; keep other errors for tests."""
        exc = sys.exc_info()[1]
        if not isinstance(exc, OSError):
            self.fake.errors.append(repr(exc))  # type: ignore[attr-defined]


class FakeOllama:
    """Run with `with FakeOllama() as fake:`; point clients at `fake.url` (OpenAI API at `fake.url + '/v1'`)."""

    def __init__(
        self,
        models: list[str] | None = None,
        *,
        num_ctx: int = 2048,
        context_length: int = 32768,
        version: str = "0.6.5",
        api_key: str | None = None,
        openai_reject: tuple[str, ...] = (),
        stall_max_s: float = 30.0,
    ) -> None:
        self.models = list(models if models is not None else [DEFAULT_MODEL])
        self.num_ctx = num_ctx  # the server's default window when a request sets no options.num_ctx
        self.context_length = context_length  # what /api/show reports as the model's trained context
        self.version = version
        self.api_key = api_key  # OpenAI API: require `Authorization: Bearer <key>` when set
        self.openai_reject = openai_reject  # OpenAI API: request fields answered with a 400 (old servers)
        self.stall_max_s = stall_max_s
        self.default = Reply()
        self.received: list[Received] = []
        self.totals = {"prompt_eval_count": 0, "eval_count": 0}
        self._replies: deque[Reply] = deque()
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self.errors: list[str] = []  # unexpected handler exceptions (a bug in the fake)
        self.sent_bytes: list[int] = []  # body bytes each chat reply wrote before it ended or the client left
        self._server = _Server(("127.0.0.1", 0), _Handler)
        self._server.fake = self  # type: ignore[attr-defined]
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05},
                                        name="fake-ollama", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return int(self._server.server_address[1])

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def queue(self, *replies: Reply) -> "FakeOllama":
        with self._lock:
            self._replies.extend(replies)
        return self

    def next_reply(self) -> Reply:
        with self._lock:
            return self._replies.popleft() if self._replies else self.default

    def chat_requests(self) -> list[Received]:
        return [r for r in self.received if r.path in ("/api/chat", "/v1/chat/completions")]

    def record(self, received: Received) -> None:
        with self._lock:
            self.received.append(received)

    def count(self, prompt: int, completion: int) -> None:
        with self._lock:
            self.totals["prompt_eval_count"] += prompt
            self.totals["eval_count"] += completion

    def wait_stall(self) -> None:
        self._closed.wait(self.stall_max_s)

    def close(self) -> None:
        self._closed.set()
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=5)

    def __enter__(self) -> "FakeOllama":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _now_iso() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S.000000000Z", time.gmtime())


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"  # like Ollama: keep-alive, chunked streams
    timeout = 5  # idle keep-alive connections end; bounded
    server_version = "fake-ollama"

    @property
    def fake(self) -> FakeOllama:
        return self.server.fake  # type: ignore[attr-defined]

    def log_message(self, format: str, *args: Any) -> None:  # quiet
        pass

    # ---- plumbing -------------------------------------------------------------------------------

    def _read_body(self) -> dict[str, Any] | None:
        length = int(self.headers.get("Content-Length") or 0)
        if length > MAX_BODY:
            self._json(413, {"error": "request body too large"})
            return None
        raw = self.rfile.read(length) if length else b""
        try:
            data = json.loads(raw) if raw else {}
        except json.JSONDecodeError:
            self._json(400, {"error": "invalid character in request body"})
            return None
        return data if isinstance(data, dict) else {}

    def _json(self, status: int, obj: Any, raw: bytes | None = None) -> None:
        body = raw if raw is not None else json.dumps(obj).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def _start_stream(self, content_type: str) -> None:
        self.send_response(200)
        self.send_header("Content-Type", content_type)
        self.send_header("Transfer-Encoding", "chunked")
        self.end_headers()

    def _chunk(self, data: bytes) -> None:
        self.wfile.write(f"{len(data):X}\r\n".encode() + data + b"\r\n")
        self.wfile.flush()
        self._sent = getattr(self, "_sent", 0) + len(data)

    def _pace(self, reply: Reply) -> bool:
        """Wait `interval_s` before a piece; False once the server is closing (ends endless replies)."""
        if reply.interval_s:
            return not self.fake._closed.wait(reply.interval_s)
        return not self.fake._closed.is_set()

    def _flood(self, size: int) -> None:
        """One line of `size` bytes that never ends in a newline (the client must not buffer it whole)."""
        block = b"x" * 65536
        left = size
        while left > 0 and not self.fake._closed.is_set():
            self._chunk(block[:left])
            left -= min(left, len(block))
        self._end_stream()

    def _pieces_of(self, reply: Reply, pieces: list[str]):
        """The pieces to stream, paced; endless replies repeat them until the client or the server leaves."""
        while True:
            for piece in pieces or (["x "] if reply.endless else []):
                if not self._pace(reply):
                    return
                yield piece
            if not reply.endless:
                return

    def _end_stream(self) -> None:
        self.wfile.write(b"0\r\n\r\n")
        self.wfile.flush()

    def _drop(self) -> None:
        """End the connection mid-body, the way a crashed server or a reset looks to the client."""
        self.close_connection = True
        try:
            self.wfile.flush()
            self.connection.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    def _record(self, body: dict[str, Any]) -> None:
        self.fake.record(Received(self.command, self.path, body, dict(self.headers.items())))

    # ---- routes ---------------------------------------------------------------------------------

    def do_GET(self) -> None:
        self._record({})
        fake = self.fake
        if self.path == "/api/version":
            self._json(200, {"version": fake.version})
        elif self.path == "/api/tags":
            self._json(200, {"models": [self._model_entry(m) for m in fake.models]})
        elif self.path == "/v1/models":
            self._json(200, {"object": "list", "data": [
                {"id": m, "object": "model", "created": int(time.time()), "owned_by": "library"} for m in fake.models]})
        elif self.path == "/":
            raw = b"Ollama is running"
            self.send_response(200)
            self.send_header("Content-Type", "text/plain; charset=utf-8")
            self.send_header("Content-Length", str(len(raw)))
            self.end_headers()
            self.wfile.write(raw)
        else:
            self._json(404, {"error": "404 page not found"})

    def do_POST(self) -> None:
        body = self._read_body()
        if body is None:
            return
        self._record(body)
        self._sent = 0
        try:
            if self.path == "/api/chat":
                self._ollama_chat(body)
            elif self.path == "/api/show":
                self._show(body)
            elif self.path == "/v1/chat/completions":
                self._openai_chat(body)
            else:
                self._json(404, {"error": "404 page not found"})
        except (BrokenPipeError, ConnectionResetError):
            self.close_connection = True  # the client gave up (timeout); nothing to tell it
        finally:
            if self.path in ("/api/chat", "/v1/chat/completions"):
                with self.fake._lock:
                    self.fake.sent_bytes.append(self._sent)

    def _model_entry(self, name: str) -> dict[str, Any]:
        return {
            "name": name, "model": name, "modified_at": "2025-01-01T00:00:00Z", "size": 986061892,
            "digest": "0" * 64,
            "details": {"parent_model": "", "format": "gguf", "family": "qwen2", "families": ["qwen2"],
                        "parameter_size": "1.5B", "quantization_level": "Q4_K_M"},
        }

    def _show(self, body: dict[str, Any]) -> None:
        name = str(body.get("model") or body.get("name") or "")
        if name not in self.fake.models:
            self._json(404, {"error": f"model '{name}' not found"})
            return
        self._json(200, {
            "modelfile": f"FROM {name}\n", "parameters": "stop \"<|im_end|>\"", "template": "{{ .Prompt }}",
            "details": self._model_entry(name)["details"],
            "model_info": {"general.architecture": "qwen2", "qwen2.context_length": self.fake.context_length},
            "capabilities": ["completion", "tools"], "modified_at": "2025-01-01T00:00:00Z",
        })

    def _plan(self, body: dict[str, Any], limit: int | None) -> tuple[Reply, list[str], int, int, str]:
        """What a reply will send: pieces, counters and done reason (num_predict and num_ctx applied)."""
        reply = self.fake.next_reply()
        pieces = list(reply.chunks) if reply.chunks is not None else _pieces(reply.text)
        done_reason = reply.done_reason
        stop = (body.get("options") or {}).get("stop") if "options" in body else body.get("stop")
        pieces, stopped = _cut_at_stop(pieces, stop)
        if stopped:
            done_reason = "stop"
        if limit is not None and limit >= 0 and len(pieces) > limit and not reply.ignore_limit:
            pieces, done_reason = pieces[:limit], "length"
        messages = body.get("messages") or []
        options = body.get("options") or {}
        num_ctx = int(options.get("num_ctx") or self.fake.num_ctx)
        prompt = estimate_prompt_tokens(messages)
        if prompt > num_ctx:
            prompt = num_ctx // 2 + 2  # Ollama's silent truncation keeps about half the window
        prompt_count = reply.prompt_eval_count if reply.prompt_eval_count is not None else prompt
        eval_count = reply.eval_count if reply.eval_count is not None else len(pieces)
        return reply, pieces, prompt_count, eval_count, done_reason

    # ---- Ollama native chat ------------------------------------------------------------------------

    def _ollama_chat(self, body: dict[str, Any]) -> None:
        model = str(body.get("model") or "")
        if model not in self.fake.models:
            self._json(404, {"error": f'model "{model}" not found, try pulling it first'})
            return
        options = body.get("options") or {}
        limit = options.get("num_predict")
        reply, pieces, prompt_count, eval_count, done_reason = self._plan(body, limit)
        if reply.stall:
            self.fake.wait_stall()
            self.close_connection = True
            return
        if reply.status != 200:
            self._json(reply.status, {"error": reply.error})
            return
        self.fake.count(prompt_count, eval_count)
        timing = {**OLLAMA_TIMING, **(reply.ollama_timing or {})}
        final = {
            "model": model, "created_at": _now_iso(), "done": True, "done_reason": done_reason,
            "prompt_eval_count": prompt_count, "eval_count": eval_count,
            **{name: ns for name, ns in timing.items() if ns is not None},
        }
        message: dict[str, Any] = {"role": "assistant", "content": ""}
        if body.get("stream", True) is False:
            if reply.malformed:
                self._json(200, None, raw=b'{"model": "' + model.encode() + b'", "message": {"role": "assist')
                return
            message["content"] = "".join(pieces)
            if reply.thinking:
                message["thinking"] = reply.thinking
            self._json(200, {**final, "message": message})
            return
        self._start_stream("application/x-ndjson")
        if reply.flood_bytes:
            self._flood(reply.flood_bytes)
            return
        if reply.thinking:
            self._chunk(json.dumps({"model": model, "created_at": _now_iso(), "done": False, "message": {
                "role": "assistant", "content": "", "thinking": reply.thinking}}).encode() + b"\n")
        for i, piece in enumerate(self._pieces_of(reply, pieces)):
            if reply.drop_after is not None and i >= reply.drop_after:
                self._drop()
                return
            if reply.malformed and i == min(1, len(pieces) - 1):
                self._chunk(b"<html>502 Bad Gateway</html>\n")
                self._end_stream()
                return
            part = {"model": model, "created_at": _now_iso(), "done": False,
                    "message": {"role": "assistant", "content": piece}}
            self._chunk(json.dumps(part).encode() + b"\n")
        if reply.drop_after is not None:
            self._drop()
            return
        if reply.mid_stream_error is not None:
            self._chunk(json.dumps({"error": reply.mid_stream_error}).encode() + b"\n")
            self._end_stream()
            return
        self._chunk(json.dumps({**final, "message": message}).encode() + b"\n")
        self._end_stream()

    # ---- OpenAI-compatible chat ----------------------------------------------------------------

    def _openai_error(self, status: int, message: str, kind: str = "api_error", code: str | None = None) -> None:
        self._json(status, {"error": {"message": message, "type": kind, "param": None, "code": code}})

    def _openai_chat(self, body: dict[str, Any]) -> None:
        fake = self.fake
        if fake.api_key is not None and self.headers.get("Authorization") != f"Bearer {fake.api_key}":
            self._openai_error(401, "Incorrect API key provided", "invalid_request_error", "invalid_api_key")
            return
        for name in fake.openai_reject:
            if name in body:
                self._openai_error(400, f"Unrecognized request argument supplied: {name}", "invalid_request_error")
                return
        model = str(body.get("model") or "")
        if model not in fake.models:
            self._openai_error(404, f'model "{model}" not found, try pulling it first', "api_error")
            return
        limit = body.get("max_tokens", body.get("max_completion_tokens"))
        reply, pieces, prompt_count, eval_count, done_reason = self._plan(body, limit)
        if reply.stall:
            fake.wait_stall()
            self.close_connection = True
            return
        if reply.status != 200:
            self._openai_error(reply.status, reply.error)
            return
        fake.count(prompt_count, eval_count)
        usage: dict[str, Any] = {"prompt_tokens": prompt_count, "completion_tokens": eval_count,
                                 "total_tokens": prompt_count + eval_count}
        if reply.cached_tokens is not None:
            usage["prompt_tokens_details"] = {"cached_tokens": reply.cached_tokens}
        cached = reply.cached_tokens or 0
        timings = {"cache_n": cached, "prompt_n": prompt_count - cached, "prompt_ms": reply.prompt_ms,
                   "prompt_per_token_ms": reply.prompt_ms / max(1, prompt_count - cached),
                   "predicted_n": eval_count, "predicted_ms": reply.predicted_ms,
                   "predicted_per_token_ms": reply.predicted_ms / max(1, eval_count)} if reply.llama_timings else None
        base = {"id": "chatcmpl-1", "created": int(time.time()), "model": model, "system_fingerprint": "fp_ollama"}
        if not body.get("stream"):
            if reply.malformed:
                self._json(200, None, raw=b"<html>502 Bad Gateway</html>")
                return
            out: dict[str, Any] = {**base, "object": "chat.completion", "choices": [{
                "index": 0, "message": {"role": "assistant", "content": "".join(pieces)},
                "finish_reason": done_reason}]}
            if reply.usage:
                out["usage"] = usage
            if timings is not None:
                out["timings"] = timings
            self._json(200, out)
            return
        self._start_stream("text/event-stream")
        if reply.flood_bytes:
            self._flood(reply.flood_bytes)
            return

        def event(obj: dict[str, Any]) -> None:
            self._chunk(b"data: " + json.dumps(obj).encode() + b"\n\n")

        for i, piece in enumerate(self._pieces_of(reply, pieces)):
            if reply.drop_after is not None and i >= reply.drop_after:
                self._drop()
                return
            if reply.malformed and i == min(1, len(pieces) - 1):
                self._chunk(b"data: {\"choices\": [{\"delta\": \n\n")
                self._end_stream()
                return
            event({**base, "object": "chat.completion.chunk", "choices": [{
                "index": 0, "delta": {"role": "assistant", "content": piece}, "finish_reason": None}]})
        if reply.drop_after is not None:
            self._drop()
            return
        wants_usage = bool((body.get("stream_options") or {}).get("include_usage"))
        last: dict[str, Any] = {**base, "object": "chat.completion.chunk", "choices": [{
            "index": 0, "delta": {"role": "assistant", "content": ""}, "finish_reason": done_reason}]}
        if wants_usage and reply.usage:
            event(last)
            last = {**base, "object": "chat.completion.chunk", "choices": [], "usage": usage}
        if timings is not None:  # llama.cpp puts them on the last chunk
            last["timings"] = timings
        event(last)
        self._chunk(b"data: [DONE]\n\n")
        self._end_stream()


def closed_port() -> int:
    """A loopback port with nothing listening (bound then released), for 'server down' tests."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
