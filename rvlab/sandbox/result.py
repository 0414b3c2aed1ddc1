"""What one sandboxed attempt produced, as plain data.

Kept separate from the runner so the loop, the event log and the lab can import the result types without
pulling in process management.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

ENDINGS = (
    "returned",  # run() returned (ok when the value is truthy)
    "raised",  # skill code raised an exception (including robot API errors it did not catch)
    "compile_error",  # the source does not compile under the sandbox policy
    "step_budget",  # too many loop iterations / calls: almost always an infinite loop
    "cpu_limit",  # the worker used its CPU-seconds rlimit (a long C-level operation)
    "memory_limit",  # the worker hit its address-space rlimit
    "wall_timeout",  # the attempt ran past its wall-clock limit and was killed
    "worker_crash",  # the worker died or broke the protocol
    "stopped",  # SandboxRunner.stop() was called
)


@dataclass(frozen=True)
class ErrorInfo:
    """Why an attempt failed, written for an LLM that has to fix the code."""

    type: str
    message: str
    line: int | None = None
    skill: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def summary(self) -> str:
        where = ""
        if self.skill or self.line:
            where = f" (skill {self.skill or '?'}, line {self.line if self.line is not None else '?'})"
        return f"{self.type}{where}: {self.message}"


@dataclass
class ExecutionResult:
    """The outcome of `SandboxRunner.run`; `to_dict()` is the `rvlab exec --json` object."""

    ok: bool
    returned: Any
    error: ErrorInfo | None
    logs: list[str]
    pre: dict[str, Any] | None
    post: dict[str, Any] | None
    sim_time_s: float
    wall_time_s: float
    ended: str
    skill: str = ""
    calls: int = 0  # robot calls forwarded to the parent (diagnostics, benchmarks)
    restored: bool = False  # the world was put back to the pre-attempt snapshot
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "returned": self.returned,
            "error": self.error.to_dict() if self.error else None,
            "logs": list(self.logs),
            "pre": self.pre,
            "post": self.post,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "ended": self.ended,
            "skill": self.skill,
            "calls": self.calls,
            "restored": self.restored,
        }
