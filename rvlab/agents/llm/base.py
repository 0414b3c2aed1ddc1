"""The one small interface every LLM backend implements.

Agents (curriculum, planner, critic, reflection) only ever see `LLMBackend.complete`; which server, recording
or offline stand-in answers is decided once, by `rvlab.agents.llm.make_backend(settings)`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol


class LLMError(RuntimeError):
    """A request failed in a way the user can fix; `fix` names the remedy (e.g. `ollama pull MODEL`)."""

    def __init__(self, message: str, fix: str = "", transient: bool = False) -> None:
        super().__init__(message if not fix else f"{message} (fix: {fix})")
        self.fix = fix
        self.transient = transient


@dataclass(frozen=True)
class Message:
    role: str  # "system" | "user" | "assistant"
    content: str


@dataclass
class LLMResponse:
    text: str
    prompt_tokens: int
    completion_tokens: int
    latency_s: float
    model: str
    backend: str
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def total_tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens


TokenCallback = Callable[[str], None]


class LLMBackend(Protocol):
    name: str  # shown in every summary and log: one of rvlab.choices.BACKEND_NAMES (test doubles use their own)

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
    ) -> LLMResponse: ...

    def describe(self) -> str:
        """One line for logs and summaries, e.g. 'ollama qwen2.5-coder:1.5b at http://127.0.0.1:11434'."""
        ...


def role_models_suffix(llm: Any) -> str:
    """`, planner: m2, critic: m3` for roles whose model differs from `llm.model` (for describe())."""
    own = {r: s.model for r, s in llm.roles.items() if s.model and s.model != llm.model}
    return "".join(f", {role}: {model}" for role, model in own.items())


def backend_label(backend: str, model: str) -> str:
    """`ollama qwen2.5-coder:1.5b`, or just `scripted` where the model is the backend's own name (the scripted
    stand-in has no model; saying its name twice reads as a typo)."""
    return backend if not model or model == backend else f"{backend} {model}"


def backend_line(backend: str, description: str, model: str) -> str:
    """A run's backend in one phrase: its description (which starts with the backend and names the model),
    plus the model only where the description does not already say it."""
    text = description or backend
    return text if not model or model == backend or model in text else f"{text}, model {model}"
