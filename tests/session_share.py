"""Work made once per test session and shared by the test files that read it (the ladder replay, the local
two-run evaluation).

Under `-n 3 --dist loadfile` two files that need the same expensive result (minutes of physics, or children
that each import torch and load the embedding model) may run in different worker processes, so the result is
kept on disk under the session's base temporary directory, which every worker of the session shares, and made
under a file lock by whichever worker asks first; the other waits for it or finds it done. The directory's
name is a hash of everything the result depends on besides the code (inputs, arguments, environment), so
different arguments never share a result, and a later session (new code) never sees this one's.

A user of the result reads it and never writes to it (copy what it needs to change).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Callable, Iterable, Iterator

import pytest

RESULT_FILE = "result.json"


def session_dir(factory: pytest.TempPathFactory) -> Path:
    """The session's base temporary directory, the same for every xdist worker of the session (a worker's own
    base is a `popen-gw<N>` folder inside it)."""
    base = factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def made_once(factory: pytest.TempPathFactory, name: str, key: Iterable[bytes],
              make: Callable[[Path], dict]) -> tuple[Path, dict]:
    """`(where, result)`: `make(where)` run in an empty directory `where` unless a process of this session has
    already made it for the same `name` and `key`; its result (JSON data) is kept in `where` and read back."""
    digest = hashlib.sha256()
    for part in key:
        digest.update(hashlib.sha256(part).digest())
    where = session_dir(factory) / f"{name}-{digest.hexdigest()[:16]}"
    result = where / RESULT_FILE
    with _locked(where.with_name(where.name + ".lock")):
        if not result.is_file():
            shutil.rmtree(where, ignore_errors=True)  # what a worker that died while making it left
            where.mkdir(parents=True)
            data = make(where)
            tmp = where / f".{RESULT_FILE}.tmp"
            tmp.write_text(json.dumps(data), encoding="utf-8")
            os.replace(tmp, result)  # written last: a result file means a finished piece of work
    return where, json.loads(result.read_text(encoding="utf-8"))


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on `path` (made if missing); another process asking waits until it is let go."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
