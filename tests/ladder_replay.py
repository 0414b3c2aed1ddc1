"""The ladder recordings' replays, each run once per test session and shared by the tests that need it.

Two recordings of the tabletop ladder: `qwen2.5-coder-1.5b` (made planning every attempt, with the whole-module
example) and `ladder-calls` (today's defaults: direct reuse, the example cut to its calls).
tests/test_replay_small_model.py and tests/test_replay_ladder_calls.py assert their outcomes, and
tests/test_replay_suite.py starts its `learned` suite replays from the first one's library and its `direct` ones
from the second's; each replayed the same nine tasks in physics for itself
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
PLANNED = "qwen2.5-coder-1.5b"  # the ladder recorded planning every attempt, with the whole-module example
CALLS = "ladder-calls"  # the ladder recorded with today's defaults
PLAN_EVERY_ATTEMPT = {"RVLAB_LOOP__REUSE": "plan"}  # recorded planning every attempt: no direct reuse (loop.reuse)
EXTRA_ENV = {PLANNED: PLAN_EVERY_ATTEMPT, CALLS: {}}
"""What each recording needs besides its expected file's "env": the first was made before direct reuse."""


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


def expected(stem: str = PLANNED) -> dict:
    return json.loads((FIXTURES / f"{stem}.expected.json").read_text(encoding="utf-8"))


def _tasks(stem: str) -> int:
    found = expected(stem)
    return len(found["tasks"] if "tasks" in found else found["outcomes"])


def ladder_args(home: Path, stem: str = PLANNED) -> list[str]:
    """The replay's command line: every task of the recording, the model it was recorded with, --json."""
    return ["--auto", "--llm", "replay", "--replay", str(FIXTURES / f"{stem}.jsonl"), "--model", "qwen2.5-coder:1.5b",
            "--tasks", str(_tasks(stem)), "--json", "--home", str(home)]


def ladder_env(stem: str = PLANNED) -> dict[str, str]:
    """The settings the recording was made with (its expected file's "env"), and what it needs besides."""
    return expected(stem)["env"] | EXTRA_ENV[stem]


def ladder_replay(factory: pytest.TempPathFactory, stem: str = PLANNED) -> LadderReplay:
    """The ladder replay of recording `stem`: made here if no process of this session has made it yet."""
    env = ladder_env(stem)
    key = ((FIXTURES / f"{stem}.jsonl").read_bytes(), (FIXTURES / f"{stem}.expected.json").read_bytes(),
           json.dumps(sorted(env.items())).encode(), json.dumps(ladder_args(Path("HOME"), stem)).encode())

    def replay(where: Path) -> dict:
        code, out, err = run_rvlab(ladder_args(where / "home", stem), env)
        return {"code": code, "out": out, "err": err}

    where, data = made_once(factory, f"ladder-replay-{stem}", key, replay)
    return LadderReplay(data["code"], data["out"], data["err"], where / "home")
