"""The ladder recording's replay, run once per test session and shared by the tests that need it.

tests/test_replay_small_model.py asserts the replay's outcome and tests/test_replay_suite.py starts its
`learned` suite replays from the library it leaves; each replayed the same nine tasks in physics for itself
(about a minute of CPU, the same result every time). The replay is made once per session, by whichever worker
asks first, keyed by everything it depends on besides the code: the recording, its expected file, the
arguments and the environment (tests/session_share.py).

A user of the result reads it and never writes to it (copy the library to change it).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest
from inprocess import run_rvlab
from session_share import made_once

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
RECORDING = FIXTURES / "qwen2.5-coder-1.5b.jsonl"
EXPECTED = FIXTURES / "qwen2.5-coder-1.5b.expected.json"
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


def ladder_env() -> dict[str, str]:
    """The settings the recording was made with (its expected file's "env"), planning every attempt."""
    return expected()["env"] | PLAN_EVERY_ATTEMPT


def ladder_replay(factory: pytest.TempPathFactory) -> LadderReplay:
    """The ladder replay: made here if no process of this session has made it yet."""
    env = ladder_env()
    key = (RECORDING.read_bytes(), EXPECTED.read_bytes(), json.dumps(sorted(env.items())).encode(),
           json.dumps(ladder_args(Path("HOME"))).encode())

    def replay(where: Path) -> dict:
        code, out, err = run_rvlab(ladder_args(where / "home"), env)
        return {"code": code, "out": out, "err": err}

    where, data = made_once(factory, "ladder-replay", key, replay)
    return LadderReplay(data["code"], data["out"], data["err"], where / "home")
