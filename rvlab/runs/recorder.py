"""A run directory: everything one learning session did, written as it happens.

Layout (documented in docs/ARCHITECTURE.md):
    runs/<id>/settings.json      the settings used (secrets masked), scene, seed, backend and models
    runs/<id>/events.jsonl       every loop event, one JSON object a line, flushed per line
    runs/<id>/llm.jsonl          every LLM exchange (role, model, prompt, completion, tokens, latency)
    runs/<id>/attempts/<task_id>-<attempt>/code.py, result.json, verdict.json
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


class JsonLines:
    """Append-only JSON lines, flushed per line; safe to call from several threads."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()
        self._fh = open(path, "a", encoding="utf-8")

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

    def attempt_dir(self, task_id: int, attempt: int) -> Path:
        path = self.dir / "attempts" / f"{task_id:03d}-{attempt}"
        path.mkdir(parents=True, exist_ok=True)
        return path

    def write_attempt_file(self, task_id: int, attempt: int, name: str, content: Any) -> None:
        text = content if isinstance(content, str) else json.dumps(content, indent=2, default=str)
        _atomic_write(self.attempt_dir(task_id, attempt) / name, text)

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
