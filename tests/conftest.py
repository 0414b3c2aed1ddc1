"""Fixtures that several test files use, found by pytest without an import.

Plain helpers stay in the modules that hold them and are imported by name (`test_agents_support`,
`test_tui_support`, `fake_ollama`, `inprocess`, `loop_support`: the learning loop's event `Collector` and
`loop_settings`, the scripted backend with its home under tmp_path); only pytest fixtures live here. Nothing
from rvlab is imported at the top, so a session that uses none of these fixtures imports no more than before.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def embedder():
    """The embedding model, loaded once per test session (a few seconds); every library in the tests shares
    it (`get_embedder()` is the process-wide one)."""
    from rvlab.library.embeddings import get_embedder

    return get_embedder().load()


@pytest.fixture
def rvlab(monkeypatch, capsys):
    """`rvlab(home, *args) -> (exit code, stdout, stderr)`: rvlab run in this process (tests/inprocess.py)."""
    from inprocess import in_process_rvlab

    return in_process_rvlab(monkeypatch, capsys)


def pytest_collection_modifyitems(items):
    """Test files holding a test marked `long` run first. Under the README's `-n 2 --dist loadfile` a file runs
    whole in one process, in collection order, so a long file collected late (the browser test, near the end
    of the alphabet) ran alone at the end while the other process sat idle: longest first balances the two.
    The sort is stable, so every other order is kept."""
    long_files = {item.nodeid.split("::")[0] for item in items if item.get_closest_marker("long")}
    items.sort(key=lambda item: item.nodeid.split("::")[0] not in long_files)
