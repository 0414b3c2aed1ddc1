"""LLM backends behind one interface, and the one place that decides which answers: `make_backend`.

Backend classes are imported lazily (PEP 562 `__getattr__`) so that modules needing only the interface
(`Message`, `LLMResponse`, `LLMError`) do not pay for importing the `ollama` client and pydantic.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from rvlab.agents.llm.base import LLMBackend, LLMError, LLMResponse, Message, TokenCallback
from rvlab.choices import BACKENDS

if TYPE_CHECKING:
    from rvlab.agents.llm.ollama_backend import OllamaBackend
    from rvlab.agents.llm.openai_backend import OpenAIBackend
    from rvlab.agents.llm.replay import RecordingBackend, ReplayBackend
    from rvlab.config import Settings

Notify = Callable[[str], None]
PROBE_TIMEOUT_S = 1.0

_LAZY = {
    "OllamaBackend": "rvlab.agents.llm.ollama_backend",
    "OpenAIBackend": "rvlab.agents.llm.openai_backend",
    "ReplayBackend": "rvlab.agents.llm.replay",
    "RecordingBackend": "rvlab.agents.llm.replay",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)  # stdout may carry --json output


@dataclass(frozen=True)
class OllamaProbe:
    answered: bool
    models: list[str] | None = None  # None when the server answered /api/version but not /api/tags


def probe_ollama(host: str, timeout_s: float = PROBE_TIMEOUT_S) -> OllamaProbe:
    """Whether an Ollama server answers at `host` within `timeout_s`, and which models it has pulled.

    `/api/tags` first (it also tells whether the model is pulled), `/api/version` as a fallback; only
    an answer in Ollama's shape counts, so some other service on the port is not mistaken for Ollama.
    """
    from rvlab.agents.llm.ollama_backend import normalize_host  # first: it keeps httpx from loading rich

    import httpx

    try:
        with httpx.Client(base_url=normalize_host(host), timeout=timeout_s) as client:
            try:
                r = client.get("/api/tags")
                data = r.json() if r.status_code == 200 else None
                if isinstance(data, dict) and isinstance(data.get("models"), list):
                    return OllamaProbe(True, [str(m.get("model") or m.get("name"))
                                              for m in data["models"] if isinstance(m, dict)])
            except ValueError:
                pass
            r = client.get("/api/version")
            data = r.json() if r.status_code == 200 else None
            return OllamaProbe(isinstance(data, dict) and "version" in data)
    except (httpx.HTTPError, ValueError, OSError):
        return OllamaProbe(False)


def _pulled(name: str, models: list[str]) -> bool:
    """Ollama treats `llama3` as `llama3:latest`."""
    return name in models or (":" not in name and f"{name}:latest" in models)


def _scripted(settings: Settings) -> LLMBackend:
    from rvlab.agents.llm.scripted import ScriptedBackend  # written separately; imported only when chosen

    return ScriptedBackend(settings)


def _auto(settings: Settings, notify: Notify) -> LLMBackend:
    from rvlab.agents.llm.ollama_backend import OllamaBackend, normalize_host

    llm = settings.llm
    host = normalize_host(llm.ollama_host)
    probe = probe_ollama(host)
    if not probe.answered:
        backend = _scripted(settings)
        notify(f"LLM: no Ollama server answered at {host}, so using the scripted backend (a deterministic "
               f"offline stand-in, not a language model); start `ollama serve` or pick --llm to change this")
        return backend
    wanted = sorted({llm.model_for(role) for role in llm.roles} | {llm.model})
    missing = [m for m in wanted if not _pulled(m, probe.models)] if probe.models is not None else []
    warning = f"; not pulled: {', '.join(missing)} (run `ollama pull {missing[0]}`)" if missing else ""
    notify(f"LLM: ollama at {host}, model {llm.model} (auto: the server answered){warning}")
    return OllamaBackend(llm, on_retry=_retry_notice(llm.retries, notify))


def _retry_notice(retries: int, notify: Notify) -> Callable[[int, LLMError, float], None]:
    """Say when a request is retried: a silent 5-minute timeout followed by a silent retry looks like a hang."""

    def on_retry(attempt: int, err: LLMError, delay_s: float) -> None:
        notify(f"LLM: {err}; retrying in {delay_s:g} s ({attempt}/{retries})")

    return on_retry


def make_backend(settings: Settings, notify: Notify = _stderr) -> LLMBackend:
    """The backend `settings.llm` asks for, wrapped in a recorder when `llm.record` is set.

    `auto` uses Ollama when a server answers at `llm.ollama_host` within about a second, else the
    scripted stand-in, and says which in one line through `notify` (which also hears about retries).
    `auto` with a `llm.replay` file means replay.
    """
    llm = settings.llm
    choice = llm.backend
    if choice == "auto" and llm.replay:
        choice = "replay"
        notify(f"LLM: replaying {llm.replay} (a replay file was given)")
    if llm.record and llm.replay and choice == "replay":
        if Path(llm.record).expanduser().resolve() == Path(llm.replay).expanduser().resolve():
            raise LLMError(f"--record and --replay name the same file {llm.replay}; recording would erase it",
                           "record to another file")
    backend: LLMBackend
    if choice == "auto":
        backend = _auto(settings, notify)
    elif choice == "ollama":
        from rvlab.agents.llm.ollama_backend import OllamaBackend

        backend = OllamaBackend(llm, on_retry=_retry_notice(llm.retries, notify))
    elif choice == "openai":
        from rvlab.agents.llm.openai_backend import OpenAIBackend

        backend = OpenAIBackend(llm, on_retry=_retry_notice(llm.retries, notify))
    elif choice == "replay":
        from rvlab.agents.llm.replay import ReplayBackend

        backend = ReplayBackend(llm.replay)
    elif choice == "scripted":
        backend = _scripted(settings)
    else:
        raise LLMError(f"unknown LLM backend {choice!r}", f"use one of {', '.join(BACKENDS)} (llm.backend / --llm)")
    if llm.record:
        from rvlab.agents.llm.replay import RecordingBackend

        backend = RecordingBackend(backend, llm.record, settings=settings.to_dict())
    return backend


__all__ = [
    "BACKENDS", "LLMBackend", "LLMError", "LLMResponse", "Message", "TokenCallback", "OllamaBackend",
    "OpenAIBackend", "ReplayBackend", "RecordingBackend", "OllamaProbe", "make_backend", "probe_ollama",
]
