"""The ladder recording's replay, run once per test session and shared by the tests that need it.

tests/test_replay_small_model.py asserts the replay's outcome and tests/test_replay_suite.py starts its
`learned` suite replays from the library it leaves; each replayed the same nine tasks in physics for itself
(about a minute of CPU, the same result every time). Under `-n 2 --dist loadfile` the two files may run in
different worker processes, so the result is kept on disk, under the session's base temporary directory that
every worker of the session shares, and made under a file lock by whichever worker asks first; the other
finds it done. The directory's name is a hash of everything the replay depends on besides the code (the
recording, its expected file, the arguments and the environment), so different arguments never share a
result, and a later session (new code) never sees this one's.

A user of the result reads it and never writes to it (copy the library to change it).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import pytest
from inprocess import run_rvlab

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
RECORDING = FIXTURES / "qwen2.5-coder-1.5b.jsonl"
EXPECTED = FIXTURES / "qwen2.5-coder-1.5b.expected.json"
RESULT_FILE = "result.json"
PLAN_EVERY_ATTEMPT = {"RVLAB_LOOP__REUSE": "plan"}  # recorded planning every attempt: no direct reuse (loop.reuse)


@dataclass(frozen=True)
class LadderReplay:
    """What `rvlab --auto --llm replay` of the ladder recording ended with, and the home it ran in."""

    code: int
    out: str
    err: str
    home: Path

    @property
    def summary(self) -> dict:
        return json.loads(self.out)

    @property
    def library(self) -> Path:
        return self.home / "library"


def expected() -> dict:
    return json.loads(EXPECTED.read_text(encoding="utf-8"))


def ladder_args(home: Path) -> list[str]:
    """The replay's command line: every task of the recording, the model it was recorded with, --json."""
    return ["--auto", "--llm", "replay", "--replay", str(RECORDING), "--model", "qwen2.5-coder:1.5b", "--tasks",
            str(len(expected()["tasks"])), "--json", "--home", str(home)]


def session_dir(factory: pytest.TempPathFactory) -> Path:
    """The session's base temporary directory, the same for every xdist worker of the session (a worker's own
    base is a `popen-gw<N>` folder inside it)."""
    base = factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def ladder_env() -> dict[str, str]:
    """The settings the recording was made with (its expected file's "env"), planning every attempt."""
    return expected()["env"] | PLAN_EVERY_ATTEMPT


def ladder_replay(factory: pytest.TempPathFactory) -> LadderReplay:
    """The ladder replay: made here if no process of this session has made it yet."""
    env = ladder_env()
    key = hashlib.sha256()
    for part in (RECORDING.read_bytes(), EXPECTED.read_bytes(), json.dumps(sorted(env.items())).encode(),
                 json.dumps(ladder_args(Path("HOME"))).encode()):
        key.update(hashlib.sha256(part).digest())
    where = session_dir(factory) / f"ladder-replay-{key.hexdigest()[:16]}"
    result = where / RESULT_FILE
    with _locked(where.with_name(where.name + ".lock")):
        if not result.is_file():
            shutil.rmtree(where, ignore_errors=True)  # what a worker that died while making it left
            home = where / "home"
            code, out, err = run_rvlab(ladder_args(home), env)
            tmp = where / f".{RESULT_FILE}.tmp"
            tmp.write_text(json.dumps({"code": code, "out": out, "err": err}), encoding="utf-8")
            os.replace(tmp, result)  # written last: a result file means a finished replay
    data = json.loads(result.read_text(encoding="utf-8"))
    return LadderReplay(data["code"], data["out"], data["err"], where / "home")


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
