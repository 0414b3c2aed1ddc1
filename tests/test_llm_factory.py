"""`make_backend`: which backend each setting gives, and what `auto` says when it chooses."""

from __future__ import annotations

import importlib
import sys
import types
from pathlib import Path
from typing import Iterator

import pytest
from fake_ollama import DEFAULT_MODEL, FakeOllama, closed_port

import rvlab.agents.llm as llm_package
from rvlab.agents.llm import OllamaProbe, make_backend, probe_ollama
from rvlab.agents.llm.base import LLMError
from rvlab.agents.llm.ollama_backend import OllamaBackend
from rvlab.agents.llm.openai_backend import OpenAIBackend
from rvlab.config import Settings


@pytest.fixture
def fake() -> Iterator[FakeOllama]:
    with FakeOllama() as server:
        yield server
        assert server.errors == [], server.errors


def settings_for(host: str, backend: str = "auto") -> Settings:
    settings = Settings()
    settings.llm.backend = backend
    settings.llm.ollama_host = host
    return settings


def test_auto_picks_ollama_when_a_server_answers(fake: FakeOllama) -> None:
    lines: list[str] = []
    backend = make_backend(settings_for(fake.url), notify=lines.append)
    assert isinstance(backend, OllamaBackend) and backend.name == "ollama"
    assert len(lines) == 1 and "ollama" in lines[0] and fake.url in lines[0] and "not pulled" not in lines[0]
    assert [r.path for r in fake.received] == ["/api/tags"]


def test_auto_warns_when_the_model_is_not_pulled(fake: FakeOllama) -> None:
    settings = settings_for(fake.url)
    settings.llm.roles["planner"].model = "qwen2.5-coder:7b"
    lines: list[str] = []
    assert isinstance(make_backend(settings, notify=lines.append), OllamaBackend)
    assert "not pulled: qwen2.5-coder:7b" in lines[0] and "ollama pull qwen2.5-coder:7b" in lines[0]


def test_probe(fake: FakeOllama) -> None:
    assert probe_ollama(fake.url) == OllamaProbe(True, [DEFAULT_MODEL])
    assert probe_ollama(f"127.0.0.1:{closed_port()}") == OllamaProbe(False)


def test_auto_falls_back_to_scripted_when_nothing_listens(monkeypatch: pytest.MonkeyPatch) -> None:
    """With a stand-in module, so this holds whatever the real scripted backend does."""

    class StandIn:
        name = "scripted"

        def __init__(self, settings: Settings) -> None:
            self.settings = settings

    module = types.ModuleType("rvlab.agents.llm.scripted")
    module.ScriptedBackend = StandIn  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "rvlab.agents.llm.scripted", module)
    settings = settings_for(f"http://127.0.0.1:{closed_port()}")
    lines: list[str] = []
    backend = make_backend(settings, notify=lines.append)
    assert isinstance(backend, StandIn) and backend.settings is settings
    assert len(lines) == 1 and "scripted" in lines[0] and "no Ollama server answered" in lines[0]
    assert "not a language model" in lines[0]


def test_auto_falls_back_to_the_real_scripted_backend() -> None:
    if not (Path(llm_package.__file__).parent / "scripted.py").is_file():
        pytest.skip("rvlab/agents/llm/scripted.py (written separately) does not exist yet")
    scripted = importlib.import_module("rvlab.agents.llm.scripted")
    lines: list[str] = []
    backend = make_backend(settings_for(f"http://127.0.0.1:{closed_port()}"), notify=lines.append)
    assert isinstance(backend, scripted.ScriptedBackend) and backend.name == "scripted"
    assert "scripted" in lines[0]


def test_explicit_choices(fake: FakeOllama) -> None:
    quiet: list[str] = []
    assert isinstance(make_backend(settings_for(fake.url, "ollama"), notify=quiet.append), OllamaBackend)
    assert isinstance(make_backend(settings_for(fake.url, "openai"), notify=quiet.append), OpenAIBackend)
    assert quiet == [] and fake.received == []  # explicit choices do not probe
    with pytest.raises(LLMError, match="--replay FILE"):
        make_backend(settings_for(fake.url, "replay"))
    with pytest.raises(LLMError, match="unknown LLM backend 'gpt'"):
        make_backend(settings_for(fake.url, "gpt"))


def test_retries_are_announced_through_notify(fake: FakeOllama) -> None:
    from fake_ollama import Reply

    fake.queue(Reply(status=500, error="runner crashed"), Reply(text="fine"))
    lines: list[str] = []
    backend = make_backend(settings_for(fake.url, "ollama"), notify=lines.append)
    assert isinstance(backend, OllamaBackend)
    backend.sleep = lambda _s: None
    r = backend.complete("planner", [], temperature=0.1, max_tokens=10, model="")
    assert r.text == "fine"
    assert len(lines) == 1 and "runner crashed" in lines[0] and "retrying in 1 s (1/2)" in lines[0]


def test_backends_do_not_load_rich() -> None:
    """httpx would import its CLI (rich) if left alone; the core must stay free of it."""
    import subprocess

    code = ("import sys, rvlab.agents.llm as m\n"
            "import rvlab.agents.llm.ollama_backend, rvlab.agents.llm.openai_backend, rvlab.agents.llm.replay\n"
            "m.probe_ollama('127.0.0.1:%d')\n"
            "print(sorted(k for k in sys.modules if k.split('.')[0] in ('rich', 'textual')))\n" % closed_port())
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_backend_is_named_once_with_its_model_where_it_has_one():
    from rvlab.agents.llm.base import backend_label, backend_line
    from rvlab.agents.llm.scripted import ScriptedBackend

    assert backend_label("scripted", "scripted") == "scripted" and backend_label("ollama", "qwen") == "ollama qwen"
    scripted = ScriptedBackend()
    line = backend_line("scripted", scripted.describe(), "scripted")
    assert line == scripted.describe() and line.count("scripted") == 1
    assert backend_line("ollama", "ollama qwen at http://h", "qwen") == "ollama qwen at http://h"
    assert backend_line("replay", "replay of f.jsonl", "qwen") == "replay of f.jsonl, model qwen"
