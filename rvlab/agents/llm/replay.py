"""Recording any backend's exchanges to JSON lines, and playing them back.

Why: a real session (minutes of a slow local model) can be re-examined offline, or turned into a
regression test that reproduces the run's decisions exactly. `RecordingBackend` wraps any backend
(`--record FILE`) and writes one line per request, flushed as it happens so a crashed run keeps what
it had. `ReplayBackend` (`--llm replay --replay FILE`) answers the n-th request with the n-th
recorded response. A replay that silently answered a different question would be worse than none,
so the n-th request must have the recorded role and the recorded prompt (decimal figures may differ by a
simulated figure's last digits, which vary between CPUs: `same_up_to_figures`); otherwise it fails with an
error naming the request that diverged and where.

File format (one JSON object a line):
  {"kind": "header", "format": "rvlab-llm-recording", "version": 1, "backend": ..., "describe": ..., "started": ...,
   "settings": {the run's settings, secrets masked} (recordings made before this was added have none)}
  {"kind": "exchange", "seq": 0, "role": ..., "model": ..., "temperature": ..., "max_tokens": ...,
   "json_schema": ..., "messages": [{"role", "content"}], "response": {LLMResponse fields} | null,
   "error": {"message", "fix", "transient"} | null}
Recorded errors (`LLMError`) are replayed as the same errors, so failure paths replay too. A replayed
response keeps the recorded text, token counts, latency and model (they describe the recorded model's
work, so reports of a replay match the original) but says `backend="replay"`, with the recorded
backend in `extra["recorded_backend"]`.

A recording carries the settings it was made with; `apply_recorded_settings` puts the ones that shape the
run's requests (scene, seed, sandbox, loop, models) back before a replay, so `--llm replay --replay FILE`
alone reproduces the run. Flags given on the command line still win (and are named in the notice).
"""

from __future__ import annotations

import dataclasses
import json
import re
import threading
import time
from pathlib import Path
from typing import Any, Callable, Mapping, TextIO

from rvlab.agents.llm.base import LLMBackend, LLMError, LLMResponse, Message, TokenCallback
from rvlab.agents.llm.transport import message_dicts, strip_fix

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

    def __init__(self, inner: LLMBackend, path: str | Path, settings: Mapping[str, Any] | None = None) -> None:
        self.inner = inner
        self.name = inner.name
        self.path = Path(path).expanduser()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._seq = 0
        self._file: TextIO | None = self.path.open("w", encoding="utf-8")
        header: dict[str, Any] = {"kind": "header", "format": FORMAT, "version": VERSION, "backend": inner.name,
                                  "describe": inner.describe(), "started": _iso_now()}
        if settings is not None:
            header["settings"] = dict(settings)
        self._write(header)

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
    try:
        text = file.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise LLMError(f"replay file {file} is not a recording: byte {exc.start} is not UTF-8 text (a binary file?)",
                       "pass a file written by --record FILE") from None
    except OSError as exc:
        raise LLMError(f"cannot read replay file {file}: {exc.strerror or exc}", "check the path and its permissions")
    # "\n" only: a recorded prompt may hold U+2028 and other characters that str.splitlines also ends lines at
    for number, raw in enumerate(text.split("\n"), start=1):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw)
            if not isinstance(obj, dict):
                raise ValueError("not a JSON object")
            kind = obj.get("kind")
            if kind == "header":
                header = obj
                continue
            if kind != "exchange":
                raise ValueError(f"unknown kind {kind!r}")
            exchanges.append(Exchange(seq=int(obj["seq"]), role=str(obj["role"]),
                                      messages=message_dicts(obj["messages"]), response=obj.get("response"),
                                      error=obj.get("error"), line=number))
        except (ValueError, KeyError, TypeError, AttributeError, RecursionError) as exc:
            # A truncated last line is what a killed recording leaves; anything else is a corrupt file.
            detail = " ".join(str(exc).split())[:120]
            raise LLMError(f"replay file {file}, line {number}: not a recorded exchange ({detail})",
                           "use a file written by --record (a run killed mid-write may leave a partial last "
                           "line: delete it)") from None
    if header and header.get("format") != FORMAT:
        raise LLMError(f"replay file {file} is not an rvlab LLM recording", "pass a file written by --record")
    if not exchanges:
        raise LLMError(f"replay file {file} holds no recorded exchanges", "pass a file written by --record FILE "
                       "during a run that asked the LLM something")
    return header, exchanges


# ---- the settings a recording was made with ----------------------------------------------------------------

REPLAYED_SETTINGS = ("sim.scene", "sim.seed", "sim.speed", "sandbox.", "loop.", "llm.model", "llm.structured_output",
                     "llm.roles.")
"""Dotted keys (or prefixes) of the settings that decide which requests a run makes; the rest (home, library,
hosts, timeouts, min_success) are the replaying user's own."""
NOT_REPLAYED = ("loop.min_success",)


def _current(settings: Any, dotted: str) -> Any:
    node = settings
    for part in dotted.split("."):
        node = node.get(part) if isinstance(node, dict) else getattr(node, part, None)
    return node


def recorded_settings(header: Mapping[str, Any]) -> dict[str, Any]:
    """The replayed settings of a recording's header as dotted keys; {} for a recording without settings."""
    from rvlab.config import flatten

    stored = header.get("settings")
    if not isinstance(stored, Mapping):
        return {}
    return {k: v for k, v in flatten(stored).items()
            if k not in NOT_REPLAYED and any(k == p or (p.endswith(".") and k.startswith(p)) for p in REPLAYED_SETTINGS)}


def apply_recorded_settings(settings: Any, explicit: Mapping[str, Any] | None = None,
                            notify: Callable[[str], None] | None = None) -> list[str]:
    """Before a replay (`llm.backend = replay`, or `auto` with `llm.replay` set): set the recording's settings on
    `settings` in place, except keys in `explicit` (the command line's flags, None = not given), and say which
    changed in one line through `notify`. Returns the changed keys. A recording without settings changes nothing.

    Raises `ConfigError` (bad input, exit 2) for a file that is not a recording or whose settings are invalid now.
    """
    from rvlab.config import ConfigError, set_dotted, validate

    llm = settings.llm
    if not llm.replay or llm.backend not in ("replay", "auto"):
        return []
    try:
        header, _ = load_recording(llm.replay)
    except LLMError as err:
        raise ConfigError(str(err)) from None
    given = {k for k, v in (explicit or {}).items() if v is not None}
    changed, kept = [], []
    for key, value in recorded_settings(header).items():
        now = _current(settings, key)
        if now == value:
            continue
        if key in given:
            kept.append(f"{key} = {now!r} (recorded {value!r})")
            continue
        try:
            set_dotted(settings, key, value, f"the settings recorded in {llm.replay}")
        except ConfigError as exc:
            raise ConfigError(f"{exc} (the recording was made by another rvlab version?)") from None
        changed.append(f"{key} = {value!r} (was {now!r})")
    validate(settings)
    if notify is not None and (changed or kept):
        line = f"replay: using the settings recorded in {llm.replay}: " + (", ".join(changed) or "none differ")
        if kept:
            line += "; kept from the command line: " + ", ".join(kept) + " (the replay may diverge)"
        notify(line)
    return [c.split(" = ", 1)[0] for c in changed]


def _first_difference(a: str, b: str) -> int:
    n = min(len(a), len(b))
    for i in range(n):
        if a[i] != b[i]:
            return i
    return n


def _snippet(text: str, at: int, width: int = 40) -> str:
    return text[max(0, at - 10): at + width]


_DECIMAL = re.compile(r"-?\d+\.(\d+)")
FIGURE_TOLERANCE = 0.002
"""How far a decimal figure in a prompt may drift from the recorded one (2 mm for lengths in metres). The physics
differs between CPUs in the last digits (Intel with AVX-512 and AMD without: "moved 0.276 m" against a recorded
"0.275 m"), so a replay that matched figures exactly would pass on the recording's machine and diverge on another."""


def _figure_close(old: str, new: str) -> bool:
    """Two printed decimals are the same figure: within FIGURE_TOLERANCE, or one unit of the coarser last place
    (a figure whose rounding flipped). Integers never come here: counts and indices must match exactly."""
    places = min(len(_DECIMAL.fullmatch(old).group(1)), len(_DECIMAL.fullmatch(new).group(1)))  # type: ignore[union-attr]
    allowed = max(FIGURE_TOLERANCE, 10.0 ** -places) + 1e-12
    return abs(float(old) - float(new)) <= allowed


def same_up_to_figures(old: str, new: str) -> bool:
    """True when two prompts differ only in decimal figures that are close (`_figure_close`): the same words, the
    same integers, the same punctuation, in the same order. What a prompt says stays checked exactly; only the
    simulated figures' last digits may differ."""
    if old == new:
        return True
    old_words, new_words = _DECIMAL.split(old), _DECIMAL.split(new)
    old_figures, new_figures = [m.group(0) for m in _DECIMAL.finditer(old)], [m.group(0) for m in _DECIMAL.finditer(new)]
    if len(old_figures) != len(new_figures):
        return False
    if old_words[::2] != new_words[::2]:  # split() interleaves the captured decimals; the text is at even places
        return False
    return all(a == b or _figure_close(a, b) for a, b in zip(old_figures, new_figures))


def describe_divergence(recorded: list[dict[str, str]], now: list[dict[str, str]]) -> str | None:
    """None when the prompts are equal (decimal figures within `FIGURE_TOLERANCE`), else where they first differ
    (message index, role, character)."""
    for i, (old, new) in enumerate(zip(recorded, now)):
        if old["role"] != new["role"]:
            return f"message {i} is {new['role']!r} now but was {old['role']!r}"
        if not same_up_to_figures(old["content"], new["content"]):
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


__all__ = ["FIGURE_TOLERANCE", "RecordingBackend", "ReplayBackend", "apply_recorded_settings", "describe_divergence",
           "load_recording", "recorded_settings", "same_up_to_figures"]
