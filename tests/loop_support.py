"""Shared helpers for the learning loop's tests (no tests here): an event sink that keeps what the loop emits,
and the settings a loop test runs with."""

from __future__ import annotations

from rvlab.config import Settings, load_settings


class Collector(list):
    """The loop's event callback: every event it is handed, in order."""

    def __call__(self, event):
        self.append(event)

    def kinds(self):
        return [e.kind for e in self]


def loop_settings(tmp_path, **overrides) -> Settings:
    """The scripted backend with its home under `tmp_path`, no config file and no environment; `overrides` are
    dotted keys (`**{"loop.retries": 1}`) and win."""
    base = {"home": str(tmp_path / "home"), "llm.backend": "scripted"}
    base.update(overrides)
    return load_settings(base, environ={}, path=tmp_path / "none.toml")
