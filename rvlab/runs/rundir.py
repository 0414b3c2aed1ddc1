"""Reading a run directory back: settings, events, summary and per-attempt files, as plain data.

Resume and report both start here, so they agree on what a run directory says. Nothing in this module
imports the simulator, the sandbox or an LLM backend: a report can be made on a machine that has only
the run directories.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from rvlab.loop.recorder import read_jsonl


class RunDirError(ValueError):
    """A path is not a run directory (nor a home or eval directory holding some)."""


def is_run_dir(path: Path) -> bool:
    return (path / "events.jsonl").is_file() or (path / "settings.json").is_file()


def _natural(path: Path) -> list[Any]:
    """run-2 before run-10."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


def runs_under_home(home: Path) -> list[Path]:
    runs = home / "runs"
    if not runs.is_dir():
        return []
    return sorted((p for p in runs.iterdir() if p.is_dir() and is_run_dir(p)), key=_natural)


def expand_run_dirs(paths: Iterable[Path | str]) -> list[Path]:
    """Run directories named by `paths`: a run directory itself, a home (its `runs/*`), or a directory of
    homes or run directories (an `rvlab eval` output). Raises RunDirError naming a path that holds none."""
    found: list[Path] = []
    for raw in paths:
        path = Path(raw).expanduser()
        if not path.is_dir():
            raise RunDirError(f"{path}: no such directory")
        if is_run_dir(path):
            found.append(path)
            continue
        under = runs_under_home(path)
        if not under:
            for child in sorted((c for c in path.iterdir() if c.is_dir()), key=_natural):
                under += [child] if is_run_dir(child) else runs_under_home(child)
        if not under:
            raise RunDirError(f"{path}: not a run directory (no events.jsonl or settings.json), and no run "
                              f"directories below it (looked in runs/ and */runs/)")
        found += under
    return found


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8", errors="replace"))
    except (OSError, ValueError, RecursionError):
        return None


@dataclass
class RunDir:
    """One run directory, loaded. Missing or torn files read as empty, never as an error: a run that
    crashed is exactly the one people want to look at."""

    path: Path
    settings: dict[str, Any] = field(default_factory=dict)  # settings.json: {"settings", "backend", ...}
    events: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] | None = None

    @classmethod
    def load(cls, path: Path | str) -> "RunDir":
        path = Path(path)
        if not path.is_dir():
            raise RunDirError(f"{path}: no such run directory")
        settings = _read_json(path / "settings.json")
        summary = _read_json(path / "summary.json")
        return cls(path=path, settings=settings if isinstance(settings, dict) else {},
                   events=read_jsonl(path / "events.jsonl"),
                   summary=summary if isinstance(summary, dict) else None)

    # --- identity ------------------------------------------------------------------------------------------

    @property
    def run_id(self) -> str:
        return str(self.settings.get("run_id") or (self.summary or {}).get("run_id") or self.path.name)

    def _started(self) -> dict[str, Any]:
        starts = [e for e in self.events if e.get("kind") == "run_started"]
        return starts[-1] if starts else {}

    @property
    def backend(self) -> str:
        return str(self.settings.get("backend") or (self.summary or {}).get("backend")
                   or self._started().get("backend") or "?")

    @property
    def models(self) -> dict[str, str]:
        models = self.settings.get("models") or self._started().get("models") or {}
        return {str(k): str(v) for k, v in models.items()}

    @property
    def model(self) -> str:
        """One model name, or `role=model, ...` when the roles use different models."""
        summary_model = (self.summary or {}).get("model")
        if isinstance(summary_model, str):
            return summary_model
        models = self.models or (summary_model if isinstance(summary_model, dict) else {})
        distinct = sorted(set(models.values()))
        if len(distinct) == 1:
            return distinct[0]
        return ", ".join(f"{role}={m}" for role, m in models.items()) or "?"

    @property
    def scene(self) -> str:
        return str(self.settings.get("scene") or self._started().get("scene") or "?")

    @property
    def seed(self) -> int | None:
        seed = self.settings.get("seed", self._started().get("seed"))
        return seed if isinstance(seed, int) else None

    @property
    def task_file(self) -> str | None:
        """The task file (suite) the run took its tasks from instead of the curriculum; None for a curriculum
        run, and for run directories older than task files."""
        value = (self.summary or {}).get("task_file") or self.setting("loop.task_file")
        return str(value) if value else None

    def setting(self, dotted: str, default: Any = None) -> Any:
        """A value of the recorded Settings, e.g. `loop.retries`."""
        node: Any = self.settings.get("settings") or {}
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                return default
            node = node[part]
        return node

    # --- files ---------------------------------------------------------------------------------------------

    def attempt_path(self, task_id: int, attempt: int, name: str) -> Path:
        return self.path / "attempts" / f"{task_id:03d}-{attempt}" / name

    def read_attempt(self, task_id: int, attempt: int, name: str) -> str | None:
        try:
            return self.attempt_path(task_id, attempt, name).read_text(encoding="utf-8", errors="replace")
        except OSError:
            return None

    def attempt_json(self, task_id: int, attempt: int, name: str) -> Any:
        return _read_json(self.attempt_path(task_id, attempt, name))

    def library_dir(self) -> Path | None:
        """The library this run stored into: the recorded one if it is still there, else the usual place
        next to a home's `runs/` (run directories get moved; an eval directory is moved whole)."""
        recorded = self.setting("library.path") or ""
        home = self.setting("home") or ""
        candidates = []
        if recorded:
            candidates.append(Path(recorded).expanduser())
        elif home:
            candidates.append(Path(home).expanduser() / "library")
        if self.path.parent.name == "runs":
            candidates.append(self.path.parent.parent / "library")
        for candidate in candidates:
            if (candidate / "skills").is_dir():
                return candidate
        return None

    # --- time ----------------------------------------------------------------------------------------------

    def segments(self) -> list[list[dict[str, Any]]]:
        """The events split at each `run_started`: one segment per process that worked on the run."""
        out: list[list[dict[str, Any]]] = []
        for event in self.events:
            if event.get("kind") == "run_started" or not out:
                out.append([])
            out[-1].append(event)
        return out

    def segment_durations(self) -> list[float]:
        """Wall seconds of each segment, first event to last (a crash ends a segment at its last line)."""
        durations = []
        for seg in self.segments():
            times = [float(e["t"]) for e in seg if isinstance(e.get("t"), (int, float))]
            durations.append(max(times) - min(times) if times else 0.0)
        return durations

    @property
    def duration_s(self) -> float:
        """The session's wall time: the summary's when the last segment finished (a resume carries the earlier
        segments' time into it), else the span of every segment (the summary predates a crash)."""
        wall = (self.summary or {}).get("wall_s")
        finished = bool(self.events) and self.events[-1].get("kind") == "run_finished"
        if isinstance(wall, (int, float)) and (finished or not self.events):
            return float(wall)
        return round(sum(self.segment_durations()), 3)


EVAL_FILE = "eval.json"
SEED_LIBRARY = "seed"
"""`rvlab eval --library seed`: each run starts from the seed skills only (the default)."""


@dataclass
class EvalInfo:
    """How an evaluation's runs started, as its `eval.json` records it (older ones record none of the fields)."""

    path: Path
    library: str | None = None  # SEED_LIBRARY, or the absolute directory each run's library was copied from
    suite: dict[str, str] | None = None  # {"name", "path"} when the runs ran a suite instead of the curriculum
    store: bool = True  # False: `--no-store`, no run stored a skill (eval.json without the field: they did)


def read_eval_info(path: Path | str) -> EvalInfo | None:
    """The EvalInfo of an evaluation directory; None when `path` is not one."""
    path = Path(path).expanduser()
    data = _read_json(path / EVAL_FILE)
    if not isinstance(data, dict):
        return None
    library, suite = data.get("library"), data.get("suite")
    return EvalInfo(path=path, library=str(library) if library else None,
                    suite={str(k): str(v) for k, v in suite.items()} if isinstance(suite, dict) else None,
                    store=data.get("store") is not False)


def shared_eval_info(paths: Iterable[Path | str]) -> EvalInfo | None:
    """The origin a set of directories shares: every one an evaluation directory with the same starting
    library, suite and storing (a report's set is then named after them); None otherwise."""
    infos = [read_eval_info(p) for p in paths]
    if not infos or any(i is None for i in infos):
        return None
    first = infos[0]
    assert first is not None
    same = all(i is not None and (i.library, i.suite, i.store) == (first.library, first.suite, first.store)
               for i in infos)
    return first if same else None
