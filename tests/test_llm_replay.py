"""Recording any backend to JSON lines and replaying it: identical answers, clear divergence errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

import pytest
from fake_ollama import FakeOllama, Reply

from rvlab.agents.llm import make_backend
from rvlab.agents.llm.base import LLMError, LLMResponse, Message
from rvlab.agents.llm.ollama_backend import OllamaBackend
from rvlab.agents.llm.replay import RecordingBackend, ReplayBackend
from rvlab.config import LLMSettings, Settings

PROPOSE = [Message("system", "Propose a task."), Message("user", "objects: cube_red, cube_blue")]
PLAN = [Message("system", "Write a skill."), Message("user", "task: stack the red cube on the blue one")]


@pytest.fixture
def fake() -> Iterator[FakeOllama]:
    with FakeOllama() as server:
        yield server
        assert server.errors == [], server.errors


def call(backend: Any, role: str, messages: list[Message], **kw: Any) -> LLMResponse:
    return backend.complete(role, messages, temperature=0.2, max_tokens=300, model="", **kw)


def record_session(fake: FakeOllama, path: Path) -> list[LLMResponse]:
    fake.queue(Reply(text='{"name": "stack_two"}', prompt_eval_count=31, eval_count=7),
               Reply(text="```python\ndef run(robot):\n    pass\n```", prompt_eval_count=52, eval_count=12))
    llm = LLMSettings(ollama_host=fake.url, retries=0)
    recorder = RecordingBackend(OllamaBackend(llm), path)
    responses = [call(recorder, "curriculum", PROPOSE, json_schema={"type": "object"}),
                 call(recorder, "planner", PLAN)]
    lines = path.read_text().splitlines()  # flushed per line: readable before close
    assert len(lines) == 3
    recorder.close()
    return responses


def test_record_then_replay_reproduces_identical_responses(fake: FakeOllama, tmp_path: Path) -> None:
    path = tmp_path / "session.jsonl"
    recorded = record_session(fake, path)
    header, *exchanges = [json.loads(line) for line in path.read_text().splitlines()]
    assert header["kind"] == "header" and header["backend"] == "ollama" and fake.url in header["describe"]
    assert [e["seq"] for e in exchanges] == [0, 1] and exchanges[0]["json_schema"] == {"type": "object"}
    assert exchanges[1]["messages"][1]["content"] == PLAN[1].content

    replay = ReplayBackend(path)
    tokens: list[str] = []
    replayed = [call(replay, "curriculum", PROPOSE), call(replay, "planner", PLAN, on_token=tokens.append)]
    for old, new in zip(recorded, replayed):
        assert (new.text, new.prompt_tokens, new.completion_tokens, new.model, new.latency_s) == (
            old.text, old.prompt_tokens, old.completion_tokens, old.model, old.latency_s)
        assert new.backend == "replay" and new.extra["recorded_backend"] == "ollama"
    assert "".join(tokens) == recorded[1].text
    assert replay.remaining == 0 and replay.name == "replay"
    assert "replay of" in replay.describe() and "ollama" in replay.describe()


def test_replay_divergence_errors_name_the_request(fake: FakeOllama, tmp_path: Path) -> None:
    path = tmp_path / "session.jsonl"
    record_session(fake, path)

    wrong_role = ReplayBackend(path)
    with pytest.raises(LLMError) as info:
        call(wrong_role, "planner", PLAN)
    assert "request #1" in str(info.value) and "curriculum" in str(info.value)

    changed = ReplayBackend(path)
    call(changed, "curriculum", PROPOSE)
    edited = [PLAN[0], Message("user", "task: stack the blue cube on the red one")]
    with pytest.raises(LLMError) as info:
        call(changed, "planner", edited)
    message = str(info.value)
    assert "replay diverged at request #2 (planner" in message
    assert "message 1 (user) differs at character 16" in message and "--record" in info.value.fix

    exhausted = ReplayBackend(path)
    call(exhausted, "curriculum", PROPOSE)
    call(exhausted, "planner", PLAN)
    with pytest.raises(LLMError, match="request #3 .*holds only 2"):
        call(exhausted, "critic", PLAN)

    lenient = ReplayBackend(path, strict=False)
    call(lenient, "curriculum", PROPOSE)
    assert "differs at character" in call(lenient, "planner", edited).extra["prompt_diverged"]


def test_recorded_errors_replay_as_errors(fake: FakeOllama, tmp_path: Path) -> None:
    path = tmp_path / "errors.jsonl"
    recorder = RecordingBackend(OllamaBackend(LLMSettings(ollama_host=fake.url, retries=0)), path)
    with pytest.raises(LLMError) as live:
        recorder.complete("planner", PLAN, temperature=0.2, max_tokens=10, model="missing:1b")
    recorder.close()
    with pytest.raises(LLMError) as again:
        call(ReplayBackend(path), "planner", PLAN)
    assert str(again.value) == str(live.value) and again.value.fix == live.value.fix


def test_recording_wrapper_is_honest_and_delegates(fake: FakeOllama, tmp_path: Path) -> None:
    recorder = RecordingBackend(OllamaBackend(LLMSettings(ollama_host=fake.url)), tmp_path / "r.jsonl")
    assert recorder.name == "ollama" and "recording to" in recorder.describe()
    assert recorder.list_models() == fake.models
    recorder.close()


def test_bad_or_missing_recordings(tmp_path: Path) -> None:
    with pytest.raises(LLMError, match="does not exist"):
        ReplayBackend(tmp_path / "nope.jsonl")
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"kind": "header", "format": "rvlab-llm-recording", "version": 1}\n{"kind": "exch')
    with pytest.raises(LLMError, match="line 2"):
        ReplayBackend(bad)


def test_make_backend_records_and_replays(fake: FakeOllama, tmp_path: Path) -> None:
    path = tmp_path / "run.jsonl"
    settings = Settings()
    settings.llm.backend, settings.llm.ollama_host, settings.llm.record = "ollama", fake.url, str(path)
    fake.queue(Reply(text="first answer"))
    live = make_backend(settings)
    assert isinstance(live, RecordingBackend) and live.name == "ollama"
    assert call(live, "critic", PLAN).text == "first answer"
    live.close()

    settings.llm.backend, settings.llm.record, settings.llm.replay = "replay", "", str(path)
    replay = make_backend(settings)
    assert isinstance(replay, ReplayBackend) and call(replay, "critic", PLAN).text == "first answer"

    settings.llm.record = str(path)
    with pytest.raises(LLMError, match="same file"):
        make_backend(settings)


def test_a_replay_accepts_a_simulated_figure_that_drifted_in_its_last_digits(fake: FakeOllama, tmp_path: Path) -> None:
    """Physics figures differ between CPUs in their last digits; a replay matches them within 2 mm, and nothing else."""
    path = tmp_path / "session.jsonl"
    fake.queue(Reply(text="ok", prompt_eval_count=3, eval_count=1))
    recorder = RecordingBackend(OllamaBackend(LLMSettings(ollama_host=fake.url, retries=0)), path)
    recorded = [Message("user", "attempt 2: cube_red moved 0.275 m, 0.0712 above; tol 0.01")]
    call(recorder, "reflection", recorded)
    recorder.close()

    def replays(text: str) -> bool:
        try:
            call(ReplayBackend(path), "reflection", [Message("user", text)])
        except LLMError:
            return False
        return True

    assert replays("attempt 2: cube_red moved 0.276 m, 0.0719 above; tol 0.01")  # the AMD host's figures
    assert replays("attempt 2: cube_red moved 0.274 m, 0.0712 above; tol 0.01")
    assert not replays("attempt 2: cube_red moved 0.285 m, 0.0712 above; tol 0.01")  # a centimetre is a change
    assert not replays("attempt 3: cube_red moved 0.275 m, 0.0712 above; tol 0.01")  # integers match exactly
    assert not replays("attempt 2: cube_blue moved 0.275 m, 0.0712 above; tol 0.01")  # so do words
    assert not replays("attempt 2: cube_red moved 0.275 m; tol 0.01")  # and the figures' count


def test_figure_comparison_allows_a_flipped_rounding_of_a_coarse_figure() -> None:
    from rvlab.agents.llm.replay import same_up_to_figures

    assert same_up_to_figures("off by 0.28 m", "off by 0.27 m")  # one unit of the last printed place
    assert not same_up_to_figures("off by 0.28 m", "off by 0.26 m")
    assert same_up_to_figures("x=-0.001", "x=0.001")
    assert not same_up_to_figures("version 2.13.0", "version 2.13.1")  # not a decimal figure: text
