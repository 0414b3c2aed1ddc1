"""What the loop needs from its collaborators, as Protocols: the world, the sandbox runner, the skill library
and the run recorder, each with only the members the loop (and `Session`) uses.

They exist so the loop's annotations say what it relies on without importing the simulator, the sandbox, the
library or the runs package (those are wired in by `rvlab.loop.session.build_session`, and `rvlab.runs`
imports the loop, not the other way round). They are structural: `World`, `SandboxRunner`, `SkillLibrary` and
`RunRecorder` satisfy them as they are, and nothing checks them at run time.
"""

from __future__ import annotations

import builtins
from pathlib import Path
from typing import Any, Callable, Iterable, Protocol, Sequence

from rvlab import events as ev


class World(Protocol):
    """`rvlab.sim.world.World`: the scene the attempts run in."""

    def observation(self) -> dict[str, Any]: ...

    def reset(self) -> None: ...

    def relayout(self, seed: int | None) -> None: ...

    def clear_start(self) -> None: ...  # after a task with a declared start (rvlab.sim.start_state)

    def add_listener(self, fn: Callable[[Any], None], every_s: float = ...) -> Callable[[], None]: ...

    def close(self) -> None: ...


class RunResult(Protocol):
    """`rvlab.sandbox.result.ExecutionResult`, as the loop reads it: through its dict."""

    def to_dict(self) -> dict[str, Any]: ...


class Runner(Protocol):
    """`rvlab.sandbox.runner.SandboxRunner`: runs one attempt's code, restoring the world on a failed ending."""

    def run(self, source: str, kwargs: dict[str, Any] | None = None, skill_name: str | None = None, *,
            on_log: Callable[[str], None] | None = None) -> RunResult: ...

    def stop(self) -> None: ...

    def close(self) -> None: ...


class Embedder(Protocol):
    def embed_one(self, text: str) -> Sequence[float]: ...


class StoredSkill(Protocol):
    """`rvlab.library.records.SkillRecord`, as far as the loop reads one it stored."""

    name: str
    version: int

    @property
    def ref(self) -> str: ...


class Library(Protocol):
    """`rvlab.library.store.SkillLibrary`: where skills are searched, read, counted and stored."""

    root: Path

    @property
    def embedder(self) -> Embedder: ...

    def names(self) -> builtins.list[str]: ...

    def list(self) -> builtins.list[Any]: ...

    def get(self, ref: str, version: int | None = None) -> Any: ...

    def search(self, query: str, k: int | None = None, tags: Iterable[str] | None = None) -> builtins.list[Any]: ...

    def add(self, source: str, provenance: dict[str, Any] | None = None) -> StoredSkill: ...

    def record_use(self, ref: str, ok: bool, version: int | None = None) -> Any: ...

    def close(self) -> None: ...


class Lines(Protocol):
    """An append-only JSON-lines file (`rvlab.loop.recorder.JsonLines`)."""

    def write(self, record: dict[str, Any]) -> None: ...


class Recorder(Protocol):
    """`rvlab.loop.recorder.RunRecorder`: an event sink that writes the run directory.

    The loop reaches it only through `rvlab.loop.recording.RunRecord`: events, plus one method per file that
    no event carries."""

    run_id: str

    @property
    def llm(self) -> Lines: ...

    def __call__(self, event: ev.Event) -> None: ...

    def write_attempt_file(self, task_id: int, attempt: int, name: str, content: Any) -> Path | None: ...

    def write_file(self, name: str, content: Any) -> None: ...

    def write_summary(self, summary: dict[str, Any]) -> None: ...

    def close(self) -> None: ...
