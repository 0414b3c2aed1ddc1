"""A run directory: everything one learning session did, written as it happens.

Layout (documented in docs/ARCHITECTURE.md, "Run directory"):
    runs/<id>/settings.json      the settings used (secrets masked), scene, seed, backend and models per role
    runs/<id>/events.jsonl       every loop event, one JSON object a line, flushed per line
    runs/<id>/llm.jsonl          every LLM exchange (role, model, prompt, completion, tokens, latency)
    runs/<id>/attempts/<task_id>-0/task.json   the approved task
    runs/<id>/attempts/<task_id>-<attempt>/code.py, result.json, logs.txt, pre.json, post.json, verdict.json
    runs/<id>/attempts/<task_id>-<attempt>/skill.py   a verified skill exactly as it went to the library
    runs/<id>/summary.json       the run summary (written at the end, rewritten after every task)

An event sink first: what an event carries in full (result.json and its split files, verdict.json,
decomposition.json, the final summary.json) is written from that event (`DERIVED`); the files no event
carries (task.json, code.py, generated.py, decision.json, store_decision.json, skill.py, tasks.json, the
per-task summary, llm.jsonl's prompts and completions) come through the loop's one seam,
`rvlab.loop.recording.RunRecord`, which calls `write_attempt_file`, `write_file`, `write_summary` and `llm`.

JSON lines are appended and flushed line by line, so a crash loses at most the line being written.

Any string can be recorded: what UTF-8 cannot hold (lone surrogates from a model's JSON escapes or a skill's
output) is written as its `\\udXXX` escape, which in a JSON file reads back as the same string. A failure to
record (a full disk, a value JSON cannot express) is reported once per file through `on_problem` and kept in
`problems`; it never raises into the loop, because losing a line of the record must not end the run.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shlex
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Callable

from rvlab.events import Event
from rvlab.textsafe import ESCAPE_ERRORS, terminal_text

ProblemHook = Callable[[str], None]
MAX_DEPTH = 100  # deeper values are recorded as a note: json would raise RecursionError on them
MAX_INT_BITS = 13_000  # about 3,900 digits: below the 4,300 Python converts to text by default


def new_run_id() -> str:
    return time.strftime("%Y%m%d-%H%M%S") + "-" + uuid.uuid4().hex[:6]


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", errors=ESCAPE_ERRORS) as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as fh:
        fh.seek(-1, os.SEEK_END)
        return fh.read(1) == b"\n"


def _stderr(text: str) -> None:
    print(terminal_text(f"rvlab: warning: {text}"), file=sys.stderr, flush=True)


def jsonable(value: Any, depth: int = 0, seen: frozenset[int] = frozenset()) -> Any:
    """A copy of `value` that json.dumps always accepts: integers too long to print as text, nesting deeper
    than MAX_DEPTH, cycles and non-string keys become short descriptive strings; other objects their str()."""
    if value is None or isinstance(value, (bool, str, float)):
        return value
    if isinstance(value, int):
        return int(value) if value.bit_length() <= MAX_INT_BITS else f"<integer of about {_digits(value)} digits>"
    if depth >= MAX_DEPTH:
        return f"<{type(value).__name__} nested deeper than {MAX_DEPTH} levels>"
    if isinstance(value, (list, tuple, dict)):
        if id(value) in seen:
            return f"<cycle: this {type(value).__name__} contains itself>"
        inner = seen | {id(value)}
        if isinstance(value, dict):
            return {k if isinstance(k, str) else _key(k): jsonable(v, depth + 1, inner) for k, v in value.items()}
        return [jsonable(v, depth + 1, inner) for v in value]
    try:
        return str(value)
    except Exception as exc:  # noqa: BLE001 - an object whose __str__ fails is still recorded
        return f"<unprintable {type(value).__name__}: {type(exc).__name__}>"


def _digits(value: int) -> int:
    return int(abs(value).bit_length() * math.log10(2)) + 1


def _key(key: Any) -> str:
    value = jsonable(key)
    return value if isinstance(value, str) else json.dumps(value)


def dumps(record: Any, **kw: Any) -> str:
    """json.dumps with `default=str`; on values it cannot express, the same record made `jsonable` first."""
    try:
        return json.dumps(record, default=str, **kw)
    except (ValueError, TypeError, RecursionError):
        return json.dumps(jsonable(record), default=str, **kw)


class _Reporter:
    """Reports the first failure per file through a hook (later ones only count), so a full disk shows one
    line per file, not one per event."""

    def __init__(self, on_problem: ProblemHook | None) -> None:
        self.on_problem: ProblemHook = on_problem or _stderr
        self.problems: list[str] = []
        self.failures = 0
        self._seen: set[str] = set()
        self._lock = threading.Lock()

    def report(self, what: str, exc: BaseException) -> None:
        text = f"could not record {what}: {type(exc).__name__}: {exc}"[:500]
        with self._lock:
            self.failures += 1
            if what in self._seen:
                return
            self._seen.add(what)
            self.problems.append(text)
        try:
            self.on_problem(text + " (the run goes on; this part of the run directory is incomplete)")
        except Exception:  # noqa: BLE001 - reporting must not fail either
            pass


class JsonLines:
    """Append-only JSON lines, flushed per line; safe to call from several threads; never raises on write."""

    def __init__(self, path: Path, reporter: _Reporter | None = None) -> None:
        self.path = path
        self.reporter = reporter or _Reporter(None)
        self._lock = threading.Lock()
        torn = path.exists() and path.stat().st_size > 0 and not _ends_with_newline(path)
        # ensure_ascii=False keeps the file readable; the error handler writes a lone surrogate as \udXXX,
        # which is the JSON escape for that very character, so the line reads back unchanged
        self._fh = open(path, "a", encoding="utf-8", errors=ESCAPE_ERRORS)
        if torn:  # a crash cut the last line: end it, so the next line (a resume's) is not glued to it
            self._fh.write("\n")
            self._fh.flush()

    def write(self, record: dict[str, Any]) -> None:
        try:
            line = dumps(record, ensure_ascii=False)
            with self._lock:
                self._fh.write(line + "\n")
                self._fh.flush()
        except Exception as exc:  # noqa: BLE001 - see the module docstring
            self.reporter.report(self.path.name, exc)

    def close(self) -> None:
        with self._lock:
            if not self._fh.closed:
                try:
                    self._fh.close()
                except OSError as exc:
                    self.reporter.report(self.path.name, exc)


class RunRecorder:
    """Event sink that mirrors the loop's events into a run directory.

    `on_problem(text)` hears about a failure to record (default: one warning line on stderr); `problems`
    keeps them. Only creating the directory may raise: without it there is no run directory at all.
    """

    # High-rate events are kept out of events.jsonl (tokens are in llm.jsonl, frames are re-creatable).
    SKIP = {"token_streamed", "frame"}

    def __init__(self, runs_dir: Path, run_id: str | None = None, resume: bool = False,
                 on_problem: ProblemHook | None = None) -> None:
        self.run_id = run_id or new_run_id()
        self.dir = runs_dir / self.run_id
        if self.dir.exists() and not resume:
            raise FileExistsError(f"run directory {self.dir} already exists")
        (self.dir / "attempts").mkdir(parents=True, exist_ok=True)
        self._reporter = _Reporter(on_problem)
        self.events = JsonLines(self.dir / "events.jsonl", self._reporter)
        self.llm = JsonLines(self.dir / "llm.jsonl", self._reporter)

    @property
    def problems(self) -> list[str]:
        """What could not be recorded (first failure per file)."""
        return self._reporter.problems

    @property
    def on_problem(self) -> ProblemHook:
        return self._reporter.on_problem

    @on_problem.setter
    def on_problem(self, hook: ProblemHook) -> None:
        self._reporter.on_problem = hook

    def _write(self, path: Path, content: Any, what: str | None = None) -> bool:
        """Write a whole file atomically (text as is, anything else as indented JSON); False if it failed."""
        try:
            text = content if isinstance(content, str) else dumps(content, indent=2)
            _atomic_write(path, text)
            return True
        except Exception as exc:  # noqa: BLE001 - see the module docstring
            self._reporter.report(what or str(path.relative_to(self.dir)), exc)
            return False

    def write_settings(self, data: dict[str, Any]) -> None:
        self._write(self.dir / "settings.json", data)

    # Files an event carries in full, written from the event (kind -> its field, the attempt's file or None
    # for summary.json): the loop only emits the event.
    DERIVED: dict[str, tuple[str, str | None]] = {
        "decomposition_ready": ("decomposition", "decomposition.json"),
        "execution_finished": ("result", "result.json"),  # with logs.txt, pre.json and post.json
        "verdict_ready": ("verdict", "verdict.json"),
        "run_finished": ("summary", None),
    }

    def __call__(self, event: Event) -> None:
        if event.kind in self.SKIP:
            return
        data = self._event_data(event)
        if data is not None:
            self.events.write(data)
            if event.kind == "run_started":
                self._note_models(data)
        if event.kind in self.DERIVED:
            self._write_derived(event)

    def _event_data(self, event: Event) -> dict[str, Any] | None:
        """The event as one line of events.jsonl (None, and reported, when not even its fields can be)."""
        try:
            return event.to_dict()
        except Exception:  # noqa: BLE001 - asdict's deep copy fails on values nested thousands deep
            try:
                data = {f.name: jsonable(getattr(event, f.name)) for f in dataclasses.fields(event)}
                data["kind"] = event.kind
                return data
            except Exception as exc:  # noqa: BLE001
                self._reporter.report(f"a {event.kind} event", exc)
                return None

    def _write_derived(self, event: Event) -> None:
        """The file an event carries (DERIVED), as the event holds it."""
        field, name = self.DERIVED[event.kind]
        content = getattr(event, field)
        if name is None:
            self.write_summary(content)
        else:
            self.write_attempt_file(event.task_id, event.attempt, name, content)

    def _note_models(self, started: dict[str, Any]) -> None:
        """Add the run id and the model per role (known once the backend is up) to settings.json."""
        path = self.dir / "settings.json"
        try:
            data = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {}
        except (OSError, ValueError):
            data = {}
        if not isinstance(data, dict):
            data = {}
        data.update({"run_id": self.run_id, "models": started.get("models", {})})
        self._write(path, data)

    def attempt_dir(self, task_id: int, attempt: int) -> Path:
        path = self.dir / "attempts" / f"{task_id:03d}-{attempt}"
        path.mkdir(parents=True, exist_ok=True)
        return path

    def write_attempt_file(self, task_id: int, attempt: int, name: str, content: Any) -> Path | None:
        """Write one file of an attempt; returns its path, or None when it could not be written."""
        what = f"attempts/{task_id:03d}-{attempt}/{name}"
        try:
            where = self.attempt_dir(task_id, attempt)
        except Exception as exc:  # noqa: BLE001
            self._reporter.report(what, exc)
            return None
        if not self._write(where / name, content, what):
            return None
        if name == "result.json" and isinstance(content, dict):
            self._split_result(task_id, attempt, content)
        return where / name

    def _split_result(self, task_id: int, attempt: int, result: dict[str, Any]) -> None:
        """The attempt's logs and pre/post state as files of their own, for reading and diffing by hand."""
        where = self.attempt_dir(task_id, attempt)
        try:
            logs = [str(line) for line in result.get("logs") or []]
        except Exception as exc:  # noqa: BLE001
            self._reporter.report(f"attempts/{task_id:03d}-{attempt}/logs.txt", exc)
            logs = []
        self._write(where / "logs.txt", "".join(line + "\n" for line in logs))
        for key in ("pre", "post"):
            if result.get(key) is not None:
                self._write(where / f"{key}.json", result[key])

    def write_file(self, name: str, content: Any) -> None:
        """A file of the run itself (e.g. `tasks.json`, the tasks a person gave), written atomically."""
        self._write(self.dir / name, content)

    def write_summary(self, summary: dict[str, Any]) -> None:
        self._write(self.dir / "summary.json", summary)

    def close(self) -> None:
        self.events.close()
        self.llm.close()


def unstored_line(error: BaseException, kept: Path | None, library: Path | None, scene: str | None,
                  seed: int | None) -> str:
    """One line for a verified skill the library refused: why, where its code is kept, and the command that
    adds it later (on the same scene and seed, so `skills add` verifies it where it was learned)."""
    reason = " ".join(str(error).split())[:300] or type(error).__name__
    if kept is None:
        return f"the verified skill could not be stored ({reason}), and its code could not be kept either"
    env = "".join(f"RVLAB_SIM__{key}={shlex.quote(str(value))} "
                  for key, value in (("SCENE", scene), ("SEED", seed)) if value not in (None, ""))
    where = f" --library {shlex.quote(str(library))}" if library is not None else ""
    return (f"the verified skill could not be stored ({reason}); its code is kept in {kept}; add it later with: "
            f"{env}rvlab skills add {shlex.quote(str(kept))}{where}")


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Read JSON lines, ignoring a torn last line (a crash mid-write) and bytes that are not UTF-8.

    Lines are split on "\\n" only: the records may hold U+2028, U+0085 and other characters that
    `str.splitlines` would also treat as line ends.
    """
    records = []
    if not path.exists():
        return records
    for line in path.read_text(encoding="utf-8", errors="replace").split("\n"):
        line = line.strip()
        if not line:
            continue
        try:
            records.append(json.loads(line))
        except (ValueError, RecursionError):
            continue
    return records
