"""The library's one contact with the sandbox and the simulator: policy checks and verification runs.

Stored code is never imported or executed in this process; it is compiled under the sandbox policy and run
by `rvlab.sandbox.runner.SandboxRunner` against a fresh scene. Everything sandbox-specific lives here so
the rest of the library stays importable (and testable) without pybullet.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Iterable

from rvlab.library.errors import LibraryError
from rvlab.library.records import Verification

if TYPE_CHECKING:
    from rvlab.library.store import SkillLibrary


class SandboxUnavailable(LibraryError):
    """rvlab.sandbox (or rvlab.sim) cannot be imported in this installation."""


def policy_errors(source: str) -> list[str]:
    """Why `source` does not compile under the sandbox policy (empty list: it does)."""
    try:
        from rvlab.sandbox.validation import validate_skill_source
    except ImportError as exc:
        raise SandboxUnavailable(f"the sandbox policy is not available ({exc}); cannot check skill code") from None
    return [str(e) for e in validate_skill_source(source)]


def _error_text(error: Any) -> str | None:
    if not error:
        return None
    summary = getattr(error, "summary", None)
    if callable(summary):
        return str(summary())
    if isinstance(error, dict):
        parts = [str(error.get("type") or "error")]
        if error.get("line"):
            parts.append(f"line {error['line']}")
        if error.get("skill"):
            parts.append(f"in {error['skill']}")
        return " ".join(parts) + f": {error.get('message', '')}"
    return str(error)


@dataclass
class VerifyJob:
    """One thing to run: code, the name it runs under, and keyword arguments (defaults if empty)."""

    name: str
    source: str
    kwargs: dict[str, Any]
    version: int | None = None


class Verifier:
    """Runs skills in the sandbox on fresh scenes: one world and one warm worker for a batch of runs,
    the world reset to the seeded layout before every run so each starts from the same state."""

    def __init__(self, library: "SkillLibrary", settings: Any, seed: int | None = None) -> None:
        try:
            from rvlab.sandbox.runner import SandboxRunner
            from rvlab.sim.scene import load_scene
            from rvlab.sim.world import World
        except ImportError as exc:
            raise SandboxUnavailable(f"the sandbox or simulator is not available ({exc}); cannot run skills") from None
        self.scene_name = settings.sim.scene
        self.seed = seed
        try:
            spec = load_scene(self.scene_name, seed)
        except ValueError as exc:  # SceneError
            raise LibraryError(f"cannot load scene {self.scene_name!r}: {exc}") from None
        self.world = World(spec, seed=seed, speed=settings.sim.speed)
        self.runner = SandboxRunner(self.world, settings.sandbox, library)

    def run(self, job: VerifyJob) -> Verification:
        self.world.reset()
        started = time.time()
        result = self.runner.run(job.source, dict(job.kwargs), job.name)
        ok = bool(getattr(result, "ok", False))
        return Verification(
            time=started,
            ok=ok,
            scene=self.scene_name,
            seed=self.seed,
            ended=getattr(result, "ended", None),
            error=None if ok else (_error_text(getattr(result, "error", None))
                                   or f"run returned {getattr(result, 'returned', None)!r}"),
            extra={"sim_time_s": getattr(result, "sim_time_s", None),
                   "wall_time_s": getattr(result, "wall_time_s", None),
                   "kwargs": dict(job.kwargs)},
        )

    def close(self) -> None:
        for thing in (self.runner, self.world):
            close = getattr(thing, "close", None)
            if close is not None:
                try:
                    close()
                except Exception:  # noqa: BLE001 - shutting down; nothing useful to report
                    pass

    def __enter__(self) -> "Verifier":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def verify_stored(library: "SkillLibrary", refs: Iterable[str], settings: Any, seed: int | None,
                  on_result: Callable[[str, Verification | None, str | None], None] | None = None,
                  ) -> list[tuple[str, Verification | None, str | None]]:
    """Re-run stored versions (resolved or pinned refs) and record each outcome in its sidecar.

    A version whose `run` has required arguments without defaults cannot be run unattended: it is
    reported as skipped with the reason, and its record is left as it was.
    """
    out: list[tuple[str, Verification | None, str | None]] = []
    records = [library.get(ref) for ref in refs]
    with Verifier(library, settings, seed) as verifier:
        for record in records:
            required = [k.name for k in record.kwargs if k.required]
            if required:
                item = (record.ref, None, f"needs arguments without defaults: {', '.join(required)}")
            else:
                source = library.read_source(record.name, record.version)
                verification = verifier.run(VerifyJob(record.name, source, {}, record.version))
                library.record_verification(record.name, record.version, verification)
                item = (record.ref, verification, None)
            out.append(item)
            if on_result:
                on_result(*item)
    return out
