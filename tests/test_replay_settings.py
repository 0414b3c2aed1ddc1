"""Recordings carry the settings they were made with and a replay applies them (flags still win, with a notice),
so `--llm replay --replay FILE` alone reproduces a run; files that are not recordings give one line and exit 2.
Recordings without settings (tests/fixtures/replay/) replay exactly as before."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from inprocess import completed, without_rvlab_settings

from rvlab.agents.llm.base import LLMResponse, Message
from rvlab.agents.llm.replay import RecordingBackend, apply_recorded_settings, load_recording, recorded_settings
from rvlab.cli import main
from rvlab.config import ConfigError, Settings, load_settings

FIXTURES = Path(__file__).parent / "fixtures" / "replay"


def fresh(**overrides: object) -> Settings:
    return load_settings(overrides, environ={}, path=Path("/nonexistent/rvlab.toml"))


class Echo:
    """The smallest backend to record from: the header is what these tests read."""

    name = "echo"

    def describe(self) -> str:
        return "echo"

    def complete(self, role: str, messages: list[Message], **kw: object) -> LLMResponse:
        return LLMResponse(text="ok", prompt_tokens=3, completion_tokens=1, latency_s=0.0, model="m", backend="echo")


def record(path: Path, settings: Settings) -> None:
    recorder = RecordingBackend(Echo(), path, settings=settings.to_dict())  # type: ignore[arg-type]
    recorder.complete("planner", [Message("user", "write code")], temperature=0.2, max_tokens=50, model="m")
    recorder.close()


def test_the_header_carries_the_settings_and_a_replay_applies_them_with_a_notice(tmp_path: Path) -> None:
    made = fresh(**{"loop.curriculum": "ladder", "loop.critic": "when_unchecked", "sim.seed": 7, "loop.tasks": 3,
                    "llm.roles.planner.max_tokens": 900, "home": str(tmp_path / "theirs")})
    path = tmp_path / "rec.jsonl"
    record(path, made)
    header, _ = load_recording(path)
    assert header["settings"]["loop"]["critic"] == "when_unchecked"
    assert "home" not in recorded_settings(header) and recorded_settings(header)["sim.seed"] == 7

    mine = fresh(**{"llm.backend": "replay", "llm.replay": str(path), "home": str(tmp_path / "mine")})
    notices: list[str] = []
    changed = apply_recorded_settings(mine, {}, notices.append)
    assert (mine.loop.curriculum, mine.loop.critic, mine.sim.seed, mine.loop.tasks) == ("ladder", "when_unchecked",
                                                                                          7, 3)
    assert mine.llm.roles["planner"].max_tokens == 900 and mine.home == str(tmp_path / "mine")  # home is yours
    assert set(changed) == {"loop.curriculum", "loop.critic", "sim.seed", "loop.tasks", "llm.roles.planner.max_tokens"}
    assert len(notices) == 1 and "loop.critic = 'when_unchecked' (was 'when_it_decides')" in notices[0]


def test_flags_given_on_the_command_line_win_and_are_named(tmp_path: Path) -> None:
    path = tmp_path / "rec.jsonl"
    record(path, fresh(**{"loop.tasks": 5, "loop.curriculum": "ladder"}))
    mine = fresh(**{"llm.backend": "replay", "llm.replay": str(path), "loop.tasks": 2})
    notices: list[str] = []
    apply_recorded_settings(mine, {"loop.tasks": 2, "sim.scene": None}, notices.append)
    assert mine.loop.tasks == 2 and mine.loop.curriculum == "ladder"
    assert "kept from the command line: loop.tasks = 2 (recorded 5)" in notices[0]


def test_a_recording_without_settings_changes_nothing(tmp_path: Path) -> None:
    # a recording made before recordings carried their settings: a real one with the header's settings removed
    lines = (FIXTURES / "suite-learned.jsonl").read_text().splitlines()
    header = json.loads(lines[0])
    header.pop("settings")
    old = tmp_path / "old.jsonl"
    old.write_text("\n".join([json.dumps(header), *lines[1:3]]) + "\n")
    mine = fresh(**{"llm.backend": "replay", "llm.replay": str(old)})
    before = mine.to_dict()
    notices: list[str] = []
    assert apply_recorded_settings(mine, {}, notices.append) == [] and notices == []
    assert mine.to_dict() == before


def test_other_backends_ignore_the_file(tmp_path: Path) -> None:
    mine = fresh(**{"llm.backend": "scripted", "llm.replay": str(tmp_path / "missing.jsonl")})
    assert apply_recorded_settings(mine, {}) == []


def test_recorded_settings_this_version_rejects_are_one_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "rec.jsonl"
    record(path, fresh())
    lines = path.read_text().splitlines()
    header = json.loads(lines[0])
    header["settings"]["loop"]["critic"] = "sometimes"
    path.write_text("\n".join([json.dumps(header)] + lines[1:]) + "\n")
    with pytest.raises(ConfigError, match="loop.critic"):
        apply_recorded_settings(fresh(**{"llm.backend": "replay", "llm.replay": str(path)}), {})


@pytest.mark.parametrize("content", [bytes(range(256)) * 8, b"not json at all\n", b"", b'{"kind": "header"}\n',
                                     b"[1, 2]\n"], ids=["binary", "text", "empty", "header-only", "not-an-object"])
def test_files_that_are_not_recordings_give_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                                content: bytes) -> None:
    path = tmp_path / "garbage.jsonl"
    path.write_bytes(content)
    with pytest.raises(SystemExit) as info:
        main(["--auto", "--llm", "replay", "--replay", str(path), "--home", str(tmp_path / "home")])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and str(path) in err
    assert not (tmp_path / "home" / "runs").exists()


@pytest.mark.timeout(480)  # the first in-process run of a worker loads torch and the embedding model (CPU, no wait)
def test_a_run_replays_from_the_file_alone(tmp_path: Path) -> None:
    """Recorded with settings that change the requests (the ladder instead of the LLM curriculum, so no curriculum
    call at all), replayed without them: the same tasks, the same outcome, and the notice says what was applied.
    Both runs in this process with streams like a child's (tests/inprocess.py; rvlab reads sys.stdout and
    sys.stderr at call time): two children would each import torch and load the embedding model again."""
    env = without_rvlab_settings()
    path = tmp_path / "rec.jsonl"

    def rvlab(*args: str, **extra: str) -> subprocess.CompletedProcess:
        return completed(["--auto", "--json", *args], env | extra)

    made = rvlab("--llm", "scripted", "--tasks", "1", "--record", str(path), "--home", str(tmp_path / "a"),
                 RVLAB_LOOP__CURRICULUM="ladder")
    assert made.returncode == 0, made.stderr[-2000:]
    out = rvlab("--llm", "replay", "--replay", str(path), "--home", str(tmp_path / "b"))
    assert out.returncode == 0, out.stderr[-2000:]
    recorded, replayed = json.loads(made.stdout), json.loads(out.stdout)
    assert "loop.curriculum = 'ladder' (was 'llm')" in out.stderr and "loop.tasks = 1 (was 9)" in out.stderr
    assert replayed["backend"] == "replay"
    assert [(t["name"], t["success"], t["attempts"]) for t in replayed["tasks"]] == \
        [(t["name"], t["success"], t["attempts"]) for t in recorded["tasks"]]
    assert replayed["tokens_total"] == recorded["tokens_total"] and replayed["llm_time"]["total"]["calls"] > 0
