"""Recording any backend's exchanges to JSON lines, and playing them back.

Why: a real session (minutes of a slow local model) can be re-examined offline, or turned into a
regression test that reproduces the run's decisions exactly. `RecordingBackend` wraps any backend
(`--record FILE`) and writes one line per request, flushed as it happens so a crashed run keeps what
it had. `ReplayBackend` (`--llm replay --replay FILE`) answers the n-th request with the n-th
recorded response. A replay that silently answered a different question would be worse than none,
so the n-th request must have the recorded role and the recorded prompt; otherwise it fails with an
error naming the request that diverged and where.

File format (one JSON object a line):
  {"kind": "header", "format": "rvlab-llm-recording", "version": 1, "backend": ..., "describe": ..., "started": ...}
  {"kind": "exchange", "seq": 0, "role": ..., "model": ..., "temperature": ..., "max_tokens": ...,
   "json_schema": ..., "messages": [{"role", "content"}], "response": {LLMResponse fields} | null,
   "error": {"message", "fix", "transient"} | null}
Recorded errors (`LLMError`) are replayed as the same errors, so failure paths replay too. A replayed
response keeps the recorded text, token counts, latency and model (they describe the recorded model's
work, so reports of a replay match the original) but says `backend="replay"`, with the recorded
backend in `extra["recorded_backend"]`.
"""

from __future__ import annotations

import dataclasses
import json
import re
import threading
import time
from pathlib import Path
from typing import Any, TextIO

from rvlab.agents.llm.base import LLMBackend, LLMError, LLMResponse, Message, TokenCallback
from rvlab.agents.llm.ollama_backend import message_dicts, strip_fix

FORMAT = "rvlab-llm-recording"
VERSION = 1
REPLAY_FIX = ("the prompts, code, scene or seed changed since the recording; run with the same inputs, or "
              "record the session again with --record FILE")


def _iso_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


class RecordingBackend:
    """Wraps a backend and appends every request and its response (or error) to a JSONL file.

    `name` is the wrapped backend's: the answers come from it, the recording only watches.
    """

    def __init__(self, inner: LLMBackend, path: str | Path) -> None:
        self.inner = inner
        self.name = inner.name
        self.path = Path(path).expanduser()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._seq = 0
        self._file: TextIO | None = self.path.open("w", encoding="utf-8")
        self._write({"kind": "header", "format": FORMAT, "version": VERSION, "backend": inner.name,
                     "describe": inner.describe(), "started": _iso_now()})

    def describe(self) -> str:
        return f"{self.inner.describe()} (recording to {self.path})"

    def __getattr__(self, attr: str) -> Any:  # e.g. list_models() of the wrapped backend
        if attr == "inner":
            raise AttributeError(attr)
        return getattr(self.inner, attr)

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
        request = {"role": role, "model": model, "temperature": temperature, "max_tokens": max_tokens,
                   "json_schema": json_schema, "messages": message_dicts(messages)}
        try:
            response = self.inner.complete(role, messages, temperature=temperature, max_tokens=max_tokens,
                                           model=model, json_schema=json_schema, on_token=on_token)
        except LLMError as err:
            self._exchange(request, None, {"message": strip_fix(err), "fix": err.fix, "transient": err.transient})
            raise
        self._exchange(request, dataclasses.asdict(response), None)
        return response

    def _exchange(self, request: dict[str, Any], response: dict[str, Any] | None, error: dict[str, Any] | None) -> None:
        with self._lock:
            seq = self._seq
            self._seq += 1
            self._write({"kind": "exchange", "seq": seq, **request, "response": response, "error": error,
                         "time": _iso_now()}, locked=True)

    def _write(self, obj: dict[str, Any], locked: bool = False) -> None:
        line = json.dumps(obj, ensure_ascii=False, default=str) + "\n"
        if locked:
            self._write_line(line)
        else:
            with self._lock:
                self._write_line(line)

    def _write_line(self, line: str) -> None:
        if self._file is None:
            raise LLMError(f"the recording {self.path} is closed", "create a new RecordingBackend")
        self._file.write(line)
        self._file.flush()

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None


@dataclasses.dataclass(frozen=True)
class Exchange:
    seq: int
    role: str
    messages: list[dict[str, str]]
    response: dict[str, Any] | None
    error: dict[str, Any] | None
    line: int  # in the file, for messages


def load_recording(path: str | Path) -> tuple[dict[str, Any], list[Exchange]]:
    """Header and exchanges of a recording, in file order; errors say which line is bad."""
    file = Path(path).expanduser()
    if not str(path):
        raise LLMError("the replay backend needs a recording", "pass --replay FILE (written earlier with --record FILE)")
    if not file.is_file():
        raise LLMError(f"replay file {file} does not exist", "record one with --record FILE, then --replay FILE")
    header: dict[str, Any] = {}
    exchanges: list[Exchange] = []
    for number, raw in enumerate(file.read_text(encoding="utf-8").splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw)
            kind = obj.get("kind")
            if kind == "header":
                header = obj
                continue
            if kind != "exchange":
                raise ValueError(f"unknown kind {kind!r}")
            exchanges.append(Exchange(seq=int(obj["seq"]), role=str(obj["role"]),
                                      messages=message_dicts(obj["messages"]), response=obj.get("response"),
                                      error=obj.get("error"), line=number))
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            # A truncated last line is what a killed recording leaves; anything else is a corrupt file.
            raise LLMError(f"replay file {file}, line {number}: not a recorded exchange ({exc})",
                           "use a file written by --record (a run killed mid-write may leave a partial last "
                           "line: delete it)") from None
    if header and header.get("format") != FORMAT:
        raise LLMError(f"replay file {file} is not an rvlab LLM recording", "pass a file written by --record")
    return header, exchanges


def _first_difference(a: str, b: str) -> int:
    n = min(len(a), len(b))
    for i in range(n):
        if a[i] != b[i]:
            return i
    return n


def _snippet(text: str, at: int, width: int = 40) -> str:
    return text[max(0, at - 10): at + width]


def describe_divergence(recorded: list[dict[str, str]], now: list[dict[str, str]]) -> str | None:
    """None when the prompts are equal, else where they first differ (message index, role, character)."""
    for i, (old, new) in enumerate(zip(recorded, now)):
        if old["role"] != new["role"]:
            return f"message {i} is {new['role']!r} now but was {old['role']!r}"
        if old["content"] != new["content"]:
            at = _first_difference(old["content"], new["content"])
            return (f"message {i} ({new['role']}) differs at character {at}: recorded "
                    f"{_snippet(old['content'], at)!r}, now {_snippet(new['content'], at)!r}")
    if len(recorded) != len(now):
        return f"the prompt has {len(now)} messages now but {len(recorded)} were recorded"
    return None


class ReplayBackend:
    """Answers the n-th request with the n-th recorded response; refuses requests that diverge."""

    name = "replay"

    def __init__(self, path: str | Path, *, strict: bool = True) -> None:
        self.path = Path(path).expanduser()
        self.header, self.exchanges = load_recording(path)
        self.strict = strict  # False: a changed prompt is noted in extra["prompt_diverged"], not an error
        self._next = 0
        self._lock = threading.Lock()

    def describe(self) -> str:
        source = self.header.get("describe") or self.header.get("backend") or "an unknown backend"
        return f"replay of {self.path} ({len(self.exchanges)} exchanges recorded from {source})"

    @property
    def remaining(self) -> int:
        """Recorded exchanges not asked for yet (a finished replay that leaves some has diverged too)."""
        return len(self.exchanges) - self._next

    def list_models(self) -> list[str]:
        return sorted({str((e.response or {}).get("model")) for e in self.exchanges if e.response})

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
        with self._lock:
            index = self._next
            if index >= len(self.exchanges):
                raise LLMError(f"replay diverged at request #{index + 1} ({role}): {self.path} holds only "
                               f"{len(self.exchanges)} requests", REPLAY_FIX)
            ex = self.exchanges[index]
            if ex.role != role:
                raise LLMError(f"replay diverged at request #{index + 1}: this run asked the {role} but the "
                               f"recording (line {ex.line}) has a {ex.role} request there", REPLAY_FIX)
            divergence = describe_divergence(ex.messages, message_dicts(messages))
            if divergence and self.strict:
                raise LLMError(f"replay diverged at request #{index + 1} ({role}, recording line {ex.line}): "
                               f"{divergence}", REPLAY_FIX)
            self._next += 1
        if ex.error is not None:
            raise LLMError(str(ex.error.get("message", "recorded error")), str(ex.error.get("fix", "")),
                           bool(ex.error.get("transient", False)))
        rec = ex.response or {}
        text = str(rec.get("text", ""))
        if on_token is not None:
            for piece in re.findall(r"\s*\S+\s*|\s+", text):  # word-sized pieces, like a live stream
                on_token(piece)
        extra = dict(rec.get("extra") or {})
        extra.update({"replayed_from": str(self.path), "recorded_seq": ex.seq,
                      "recorded_backend": rec.get("backend", "")})
        if divergence:
            extra["prompt_diverged"] = divergence
        return LLMResponse(text=text, prompt_tokens=int(rec.get("prompt_tokens", 0)),
                           completion_tokens=int(rec.get("completion_tokens", 0)),
                           latency_s=float(rec.get("latency_s", 0.0)), model=str(rec.get("model", model)),
                           backend=self.name, extra=extra)


__all__ = ["RecordingBackend", "ReplayBackend", "load_recording", "describe_divergence"]
