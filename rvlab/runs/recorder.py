"""A run directory: everything one learning session did, written as it happens.

Layout (documented in docs/ARCHITECTURE.md, "Run directory"):
    runs/<id>/settings.json      the settings used (secrets masked), scene, seed, backend and models per role
    runs/<id>/events.jsonl       every loop event, one JSON object a line, flushed per line
    runs/<id>/llm.jsonl          every LLM exchange (role, model, prompt, completion, tokens, latency)
    runs/<id>/attempts/<task_id>-0/task.json   the approved task
    runs/<id>/attempts/<task_id>-<attempt>/code.py, result.json, logs.txt, pre.json, post.json, verdict.json
    runs/<id>/summary.json       the run summary (written at the end, rewritten after every task)

JSON lines are appended and flushed line by line, so a crash loses at most the line being written.
"""

from __future__ import annotations

import json
import os
import threading
import time
import uuid
from pathlib import Path
from typing import Any

from rvlab.events import Event


def new_run_id() -> str:
    return time.strftime("%Y%m%d-%H%M%S") + "-" + uuid.uuid4().hex[:6]


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as fh:
        fh.seek(-1, os.SEEK_END)
        return fh.read(1) == b"\n"


class JsonLines:
    """Append-only JSON lines, flushed per line; safe to call from several threads."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()
        torn = path.exists() and path.stat().st_size > 0 and not _ends_with_newline(path)
        self._fh = open(path, "a", encoding="utf-8")
        if torn:  # a crash cut the last line: end it, so the next line (a resume's) is not glued to it
            self._fh.write("\n")
            self._fh.flush()

    def write(self, record: dict[str, Any]) -> None:
        line = json.dumps(record, default=str, ensure_ascii=False)
        with self._lock:
            self._fh.write(line + "\n")
            self._fh.flush()

    def close(self) -> None:
        with self._lock:
            if not self._fh.closed:
                self._fh.close()


class RunRecorder:
    """Event sink that mirrors the loop's events into a run directory."""

    # High-rate events are kept out of events.jsonl (tokens are in llm.jsonl, frames are re-creatable).
    SKIP = {"token_streamed", "frame"}

    def __init__(self, runs_dir: Path, run_id: str | None = None, resume: bool = False) -> None:
        self.run_id = run_id or new_run_id()
        self.dir = runs_dir / self.run_id
        if self.dir.exists() and not resume:
            raise FileExistsError(f"run directory {self.dir} already exists")
        (self.dir / "attempts").mkdir(parents=True, exist_ok=True)
        self.events = JsonLines(self.dir / "events.jsonl")
        self.llm = JsonLines(self.dir / "llm.jsonl")

    def write_settings(self, data: dict[str, Any]) -> None:
        _atomic_write(self.dir / "settings.json", json.dumps(data, indent=2, default=str))

    def __call__(self, event: Event) -> None:
        if event.kind in self.SKIP:
            return
        self.events.write(event.to_dict())
        if event.kind == "run_started":
            self._note_models(event.to_dict())

    def _note_models(self, started: dict[str, Any]) -> None:
        """Add the run id and the model per role (known once the backend is up) to settings.json."""
        path = self.dir / "settings.json"
        try:
            data = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {}
        except (OSError, json.JSONDecodeError):
            data = {}
        data.update({"run_id": self.run_id, "models": started.get("models", {})})
        _atomic_write(path, json.dumps(data, indent=2, default=str))

    def attempt_dir(self, task_id: int, attempt: int) -> Path:
        path = self.dir / "attempts" / f"{task_id:03d}-{attempt}"
        path.mkdir(parents=True, exist_ok=True)
        return path

    def write_attempt_file(self, task_id: int, attempt: int, name: str, content: Any) -> None:
        text = content if isinstance(content, str) else json.dumps(content, indent=2, default=str)
        _atomic_write(self.attempt_dir(task_id, attempt) / name, text)
        if name == "result.json" and isinstance(content, dict):
            self._split_result(task_id, attempt, content)

    def _split_result(self, task_id: int, attempt: int, result: dict[str, Any]) -> None:
        """The attempt's logs and pre/post state as files of their own, for reading and diffing by hand."""
        where = self.attempt_dir(task_id, attempt)
        logs = [str(line) for line in result.get("logs") or []]
        _atomic_write(where / "logs.txt", "".join(line + "\n" for line in logs))
        for key in ("pre", "post"):
            if result.get(key) is not None:
                _atomic_write(where / f"{key}.json", json.dumps(result[key], indent=2, default=str))

    def write_file(self, name: str, content: Any) -> None:
        """A file of the run itself (e.g. `tasks.json`, the tasks a person gave), written atomically."""
        text = content if isinstance(content, str) else json.dumps(content, indent=2, default=str)
        _atomic_write(self.dir / name, text)

    def write_summary(self, summary: dict[str, Any]) -> None:
        _atomic_write(self.dir / "summary.json", json.dumps(summary, indent=2, default=str))

    def close(self) -> None:
        self.events.close()
        self.llm.close()


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Read JSON lines, ignoring a torn last line (a crash mid-write)."""
    records = []
    if not path.exists():
        return records
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records
