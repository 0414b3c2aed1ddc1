"""What one sandboxed attempt produced, as plain data.

Kept separate from the runner so the loop, the event log and the lab can import the result types without
pulling in process management.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

ENDINGS = (
    "returned",  # run() returned (ok when the value is truthy and holds no NaN or infinity: `returned_ok`)
    "raised",  # skill code raised an exception (including robot API errors it did not catch)
    "compile_error",  # the source does not compile under the sandbox policy
    "step_budget",  # too many loop iterations / calls: almost always an infinite loop
    "cpu_limit",  # the worker used its CPU-seconds rlimit (a long C-level operation)
    "memory_limit",  # the worker hit its address-space rlimit
    "wall_timeout",  # the attempt ran past its wall-clock limit and was killed
    "worker_crash",  # the worker died or broke the protocol
    "stopped",  # SandboxRunner.stop() was called
)


def finite(value: Any) -> bool:
    """False when a float anywhere in `value` (nested lists, tuples, dict keys and values) is NaN or infinite.
    Walked without recursion: a returned value may be deeply nested."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, float) and not math.isfinite(item):
            return False
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, (list, tuple)):
            stack.extend(item)
    return True


def returned_ok(value: Any) -> bool:
    """Whether what run() returned counts as success: truthy and finite. Why finite: `bool(float("nan"))` is
    True, so a skill whose arithmetic failed (`return dist < tol and math.nan`, `return error` with error NaN)
    read as success; a NaN or infinity in a result is a computation gone wrong, never an achievement."""
    return bool(value) and finite(value)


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
