"""Exceptions as the lab shows them: a title, what happened, and the fix. Never a traceback on the screen.

Unexpected exceptions are written with their traceback to `<home>/lab.log` and shown as one line plus
where the details are.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Problem:
    title: str
    message: str
    fix: str = ""
    kind: str = "error"  # llm | library | config | sandbox | error


def _strip_fix(text: str) -> str:
    i = text.rfind(" (fix: ")
    return text[:i] if i > 0 and text.endswith(")") else text


def describe(exc: BaseException, log_path: Path | None = None) -> Problem:
    from rvlab.agents.llm.base import LLMError
    from rvlab.config import ConfigError

    if isinstance(exc, LLMError):
        msg = _strip_fix(str(exc))
        fix = exc.fix or "check the LLM settings (F4)"
        title = "LLM backend unavailable" if ("reach" in msg or "connection" in msg) else "LLM request failed"
        if "not available" in msg or "not found" in msg or "pull" in fix:
            title = "Model missing"
        return Problem(title, msg, fix, "llm")
    from rvlab.sim.scene import SceneError

    if isinstance(exc, SceneError):
        return Problem("Scene problem", str(exc), "pick another scene (`rvlab scene list`) with --scene NAME|FILE, "
                       "or fix the scene file", "config")
    if isinstance(exc, ConfigError):
        return Problem("Bad setting", str(exc), "fix the value in Settings (F4) or in rvlab.toml", "config")
    try:
        from rvlab.library.errors import LibraryError, LibraryLocked
    except ImportError:  # pragma: no cover
        LibraryError = LibraryLocked = ()  # type: ignore[assignment]
    if LibraryLocked and isinstance(exc, LibraryLocked):
        return Problem("Skill library locked", str(exc),
                       "close the other rvlab process using this library, or start the lab with --library DIR "
                       "(or --qdrant-url for a shared Qdrant server)", "library")
    if LibraryError and isinstance(exc, LibraryError):
        return Problem("Skill library problem", str(exc), "run `rvlab skills doctor`, or pick another --library",
                       "library")
    if isinstance(exc, ModuleNotFoundError) and exc.name and exc.name.startswith("rvlab"):
        return Problem("Part of rvlab is missing", f"{exc.name} cannot be imported",
                       "this build of rvlab is incomplete; reinstall it (pip install -e .)", "error")
    if isinstance(exc, FileNotFoundError):
        return Problem("File not found", str(exc), "check the path", "error")
    if isinstance(exc, PermissionError):
        return Problem("Permission denied", str(exc), "check the permissions of the path", "error")
    where = log_error(exc, log_path)
    return Problem("Unexpected error", f"{type(exc).__name__}: {exc}",
                   f"details are in {where}" if where else "", "error")


def log_error(exc: BaseException, log_path: Path | None) -> str:
    if log_path is None:
        return ""
    try:
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, "a", encoding="utf-8") as fh:
            fh.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
            fh.write("".join(traceback.format_exception(exc)))
        return str(log_path)
    except OSError:
        return ""


def sandbox_problem(result: dict) -> Problem | None:
    """A readable problem for an attempt that ended in a sandbox limit or violation (None when it returned)."""
    ended = str(result.get("ended", ""))
    if ended in ("", "returned", "raised"):
        return None
    error = result.get("error") or {}
    msg = str(error.get("message", "")) if isinstance(error, dict) else str(error)
    fixes = {
        "compile_error": "the code breaks the sandbox policy or does not compile; edit it or regenerate",
        "step_budget": "the skill ran too many Python steps (a loop that never ends?); edit it or raise "
                       "sandbox.step_budget",
        "cpu_limit": "the skill used too much CPU; raise sandbox.cpu_limit_s if it is legitimate",
        "memory_limit": "the skill used too much memory; raise sandbox.memory_limit_mb if it is legitimate",
        "wall_timeout": "the skill ran too long; raise sandbox.wall_timeout_s or sandbox.sim_budget_s",
        "worker_crash": "the sandbox worker died; see the log, retry the attempt",
        "stopped": "you stopped the attempt; the world was restored",
    }
    titles = {"compile_error": "Sandbox refused the code", "stopped": "Attempt stopped",
              "worker_crash": "Sandbox worker crashed"}
    return Problem(titles.get(ended, f"Sandbox limit: {ended.replace('_', ' ')}"), msg or ended, fixes.get(ended, ""),
                   "sandbox")
