"""What the model server says about the time of each call, and the run's totals of it.

Why: the run's time is the LLM's time, and most of it goes into evaluating prompts unless consecutive prompts
share a prefix the server can reuse. Each backend turns its server's own figures into a `ServerTiming` (kept in
`LLMResponse.extra["server_timing"]`, hence in `llm.jsonl` and in recordings), and `LLMTime` adds them up per
role for the run summary and the report. A figure the server did not send stays None, never a guess:

- Ollama's API sends `prompt_eval_count` (only the prompt tokens it *evaluated*: a cached prefix is not counted),
  `prompt_eval_duration`, `eval_count`, `eval_duration`, `load_duration` and `total_duration` (nanoseconds),
  but no cached-token count, so the cached share is unknown on it.
- An OpenAI-compatible server sends `usage` (`prompt_tokens` counts the *whole* prompt), some of them
  `usage.prompt_tokens_details.cached_tokens`; llama.cpp's server adds `timings` (`prompt_n` evaluated and
  `cache_n` reused prompt tokens, `prompt_ms`, `predicted_n`, `predicted_ms`).

The prompt-evaluation/generation split is counted only where the server reported both parts (a proxy that sends
one `eval_duration` for the whole call says nothing about the split).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any, Iterable, Mapping

OLLAMA_FIELDS = ("prompt_eval_count", "prompt_eval_duration", "eval_count", "eval_duration", "load_duration",
                 "total_duration")
LLAMA_CPP_TIMINGS = ("prompt_n", "prompt_ms", "predicted_n", "predicted_ms", "cache_n")
COUNTS = {
    "evaluated": "prompt tokens the server evaluated (Ollama's prompt_eval_count: a reused cached prefix is not "
                 "counted)",
    "all": "all prompt tokens, cached ones included (the OpenAI-compatible usage.prompt_tokens)",
    "estimate": "a rough estimate (about 4 characters a token): the server reported no count",
    "proxy": "prompt_eval_count from an Ollama API that reports no prompt_eval_duration: a proxy (such as "
             "ollama_shim.py in front of llama.cpp) whose count may include cached tokens",
}
UNREPORTED = "not reported (the scripted stand-in, or a recording made before server timings were kept)"


def _int(value: Any) -> int | None:
    return int(value) if isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0 else None


def _seconds(value: Any, per_second: float) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
        return None
    return round(value / per_second, 6)


@dataclass
class ServerTiming:
    """One call's figures as the server reported them (None: not reported); `reported` keeps its raw fields."""

    api: str  # "ollama" | "openai"
    prompt_counted: str  # what the backend's prompt_tokens counts: a key of COUNTS
    prompt_tokens: int | None = None  # the whole prompt, cached part included
    prompt_evaluated: int | None = None
    prompt_cached: int | None = None
    completion_tokens: int | None = None
    prompt_eval_s: float | None = None
    generation_s: float | None = None
    load_s: float | None = None
    server_total_s: float | None = None
    reported: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def from_ollama(final: Any) -> ServerTiming:
    """From the final message of an Ollama chat (the client's ChatResponse, or a dict of the same fields)."""
    get = final.get if isinstance(final, Mapping) else (lambda name: getattr(final, name, None))
    raw = {name: get(name) for name in OLLAMA_FIELDS if get(name) is not None}
    prompt_eval_s = _seconds(raw.get("prompt_eval_duration"), 1e9)
    generation_s = _seconds(raw.get("eval_duration"), 1e9)
    counted = "evaluated" if "prompt_eval_count" in raw else "estimate"
    if prompt_eval_s is None:  # a proxy's: eval_duration alone may cover the whole call, the count all tokens
        generation_s = None
        counted = "proxy" if counted == "evaluated" else counted
    return ServerTiming(api="ollama", prompt_counted=counted,
                        prompt_evaluated=_int(raw.get("prompt_eval_count")) if counted == "evaluated" else None,
                        completion_tokens=_int(raw.get("eval_count")), prompt_eval_s=prompt_eval_s,
                        generation_s=generation_s, load_s=_seconds(raw.get("load_duration"), 1e9),
                        server_total_s=_seconds(raw.get("total_duration"), 1e9), reported=raw)


def from_openai(usage: Mapping[str, Any] | None, timings: Mapping[str, Any] | None) -> ServerTiming:
    """From an OpenAI-compatible reply's `usage` and, where the server sends it (llama.cpp), `timings`."""
    usage = usage if isinstance(usage, Mapping) else {}
    timings = timings if isinstance(timings, Mapping) else {}
    details = usage.get("prompt_tokens_details")
    cached = _int(details.get("cached_tokens")) if isinstance(details, Mapping) else None
    if cached is None:
        cached = _int(timings.get("cache_n"))
    total = _int(usage.get("prompt_tokens"))
    evaluated = _int(timings.get("prompt_n"))
    if total is None and evaluated is not None and cached is not None:
        total = evaluated + cached
    if evaluated is None and total is not None and cached is not None:
        evaluated = max(0, total - cached)
    prompt_eval_s = _seconds(timings.get("prompt_ms"), 1e3)
    generation_s = _seconds(timings.get("predicted_ms"), 1e3)
    completion = _int(usage.get("completion_tokens"))
    if completion is None:
        completion = _int(timings.get("predicted_n"))
    raw: dict[str, Any] = {}
    if usage:
        raw["usage"] = dict(usage)
    if timings:
        raw["timings"] = {k: timings[k] for k in LLAMA_CPP_TIMINGS if k in timings}
    return ServerTiming(api="openai", prompt_counted="all" if _int(usage.get("prompt_tokens")) is not None
                        else "estimate", prompt_tokens=total, prompt_evaluated=evaluated, prompt_cached=cached,
                        completion_tokens=completion, prompt_eval_s=prompt_eval_s, generation_s=generation_s,
                        reported=raw)


# ---- totals over a run ------------------------------------------------------------------------------------


@dataclass
class RoleTime:
    """The sums of one role's calls; each server figure over the calls that reported it (`*_calls` says how many)."""

    calls: int = 0
    latency_s: float = 0.0  # as rvlab waited for it (request to last byte), every call
    prompt_tokens: int = 0  # as the backend counted them (what the run's token totals add up; see `counted`)
    completion_tokens: int = 0
    counted: dict[str, int] = field(default_factory=dict)  # what prompt_tokens counted (a key of COUNTS) -> calls
    server_total_s: float = 0.0
    load_s: float = 0.0
    split_calls: int = 0  # calls that reported both prompt-evaluation and generation time
    prompt_eval_s: float = 0.0
    generation_s: float = 0.0
    evaluated_calls: int = 0  # calls that reported how many prompt tokens were evaluated
    prompt_evaluated: int = 0
    cache_calls: int = 0  # calls that reported the whole prompt and its cached part
    prompt_seen: int = 0  # the whole prompts of cache_calls
    prompt_cached: int = 0

    def add(self, latency_s: float, timing: Mapping[str, Any] | None, prompt_tokens: int = 0,
            completion_tokens: int = 0) -> None:
        self.calls += 1
        self.latency_s += max(0.0, float(latency_s or 0.0))
        self.prompt_tokens += int(prompt_tokens or 0)
        self.completion_tokens += int(completion_tokens or 0)
        t = timing if isinstance(timing, Mapping) else {}
        kind = str(t.get("prompt_counted") or "unknown")
        self.counted[kind] = self.counted.get(kind, 0) + 1
        self.server_total_s += float(t.get("server_total_s") or 0.0)
        self.load_s += float(t.get("load_s") or 0.0)
        if t.get("prompt_eval_s") is not None and t.get("generation_s") is not None:
            self.split_calls += 1
            self.prompt_eval_s += float(t["prompt_eval_s"])
            self.generation_s += float(t["generation_s"])
        if t.get("prompt_evaluated") is not None:
            self.evaluated_calls += 1
            self.prompt_evaluated += int(t["prompt_evaluated"])
        if t.get("prompt_tokens") is not None and t.get("prompt_cached") is not None:
            self.cache_calls += 1
            self.prompt_seen += int(t["prompt_tokens"])
            self.prompt_cached += int(t["prompt_cached"])

    def merge(self, other: "RoleTime") -> None:
        for f in fields(self):
            if f.name == "counted":
                for kind, n in other.counted.items():
                    self.counted[kind] = self.counted.get(kind, 0) + n
            else:
                setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))

    def to_dict(self) -> dict[str, Any]:
        split = self.split_calls > 0
        return {
            "calls": self.calls, "llm_s": round(self.latency_s, 3),
            "prompt_tokens": self.prompt_tokens, "completion_tokens": self.completion_tokens,
            "prompt_tokens_counted": dict(self.counted),
            "server_total_s": round(self.server_total_s, 3), "load_s": round(self.load_s, 3),
            "split_calls": self.split_calls, "prompt_eval_s": round(self.prompt_eval_s, 3) if split else None,
            "generation_s": round(self.generation_s, 3) if split else None,
            "evaluated_calls": self.evaluated_calls,
            "prompt_tokens_evaluated": self.prompt_evaluated if self.evaluated_calls else None,
            "cache_calls": self.cache_calls, "prompt_tokens_seen": self.prompt_seen,
            "prompt_tokens_cached": self.prompt_cached,
            "cached_share": round(self.prompt_cached / self.prompt_seen, 4) if self.prompt_seen else None,
        }


class LLMTime:
    """The run's LLM time per role, from each call's latency and `extra["server_timing"]`."""

    def __init__(self) -> None:
        self.roles: dict[str, RoleTime] = {}

    def add(self, role: str, latency_s: float, extra: Mapping[str, Any] | None, prompt_tokens: int = 0,
            completion_tokens: int = 0) -> None:
        timing = extra.get("server_timing") if isinstance(extra, Mapping) else None
        self.roles.setdefault(role, RoleTime()).add(latency_s, timing, prompt_tokens, completion_tokens)

    def add_records(self, records: Iterable[Mapping[str, Any]]) -> "LLMTime":
        """Calls as `llm.jsonl` records them (role, latency_s, prompt_tokens, completion_tokens, extra)."""
        for r in records:
            if isinstance(r, Mapping) and r.get("role"):
                try:
                    self.add(str(r["role"]), float(r.get("latency_s") or 0.0), r.get("extra"),
                             int(r.get("prompt_tokens") or 0), int(r.get("completion_tokens") or 0))
                except (TypeError, ValueError):
                    continue  # a damaged record: the report still reads the rest
        return self

    def merge(self, other: "LLMTime") -> "LLMTime":
        for role, part in other.roles.items():
            self.roles.setdefault(role, RoleTime()).merge(part)
        return self

    def total(self) -> RoleTime:
        out = RoleTime()
        for part in self.roles.values():
            out.merge(part)
        return out

    def summary(self, verified: int) -> dict[str, Any]:
        """LLM seconds per verified task, the split, the cached share, per role and overall, with what the
        token figures count."""
        total = self.total()
        return {
            "verified_tasks": verified,
            "llm_s_per_verified_task": round(total.latency_s / verified, 2) if verified else None,
            "total": total.to_dict(),
            "per_role": {role: part.to_dict() for role, part in sorted(self.roles.items())},
            "counts": {kind: COUNTS.get(kind, UNREPORTED)
                       for kind in total.counted},
        }



def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def describe_llm_time(summary: Mapping[str, Any] | None) -> str:
    """One line for the end of a run: seconds per verified task, the split and the cached share, each saying
    what it rests on."""
    if not summary or not (summary.get("total") or {}).get("calls"):
        return "LLM time: no calls"
    total = summary["total"]
    per_task = summary.get("llm_s_per_verified_task")
    parts = [f"LLM time {total['llm_s']:.1f} s"
             + (f", {per_task:.1f} s per verified task ({summary['verified_tasks']} verified)" if per_task is not None
                else ", no verified task")]
    if total.get("split_calls"):
        parts.append(f"prompt evaluation {total['prompt_eval_s']:.1f} s, generation {total['generation_s']:.1f} s "
                     f"({total['split_calls']} of {total['calls']} calls reported both)")
    else:
        parts.append("prompt evaluation vs generation not reported by the server")
    if total.get("cache_calls"):
        parts.append(f"cached share of prompt tokens {_pct(total['cached_share'])} ({total['cache_calls']} calls)")
    else:
        parts.append("cached share not reported (the Ollama API does not say; the OpenAI-compatible one does)")
    return "; ".join(parts)


__all__ = ["COUNTS", "LLMTime", "RoleTime", "ServerTiming", "describe_llm_time", "from_ollama", "from_openai"]
