"""Fixtures that several test files use, found by pytest without an import.

Plain helpers stay in the modules that hold them and are imported by name (`test_agents_support`,
`test_tui_support`, `fake_ollama`, `inprocess`, `loop_support`: the learning loop's event `Collector` and
`loop_settings`, the scripted backend with its home under tmp_path); only pytest fixtures live here. Nothing
from rvlab is imported at the top, so a session that uses none of these fixtures imports no more than before.
"""

from __future__ import annotations

import collections
import os

import pytest
from hypothesis import settings

# Generated tests draw the same examples on every run unless told otherwise: a test command that fails on one
# run and passes on the next (examples drawn from a fresh seed each time) cannot gate what lands. The draws
# still come from the generators, so what they show holds for cases nobody chose; to look further, run with
# HYPOTHESIS_PROFILE=explore (a fresh seed each run) and fix what it finds in the mechanism, never in the test.
settings.register_profile("fixed", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fixed"))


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


def pytest_configure(config):
    """Keep the order `pytest_collection_modifyitems` gives. pytest-xdist's `--dist loadfile` reorders the files
    by their number of tests unless told not to (`--loadscope-reorder`, on by default), which put the few-test
    long files (the browser test, the Ray evaluation) near the end of the queue whatever order they were
    collected in, so one process ran them alone while the other sat idle."""
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(items):
    """Test files holding a test marked `long` run first, then the rest by their number of tests, most first
    (xdist's own heuristic for the work a file holds). Under the README's `-n 3 --dist loadfile` a file runs
    whole in one process and each process takes the next file from the front of this order, so the long ones
    start at once and what is left for the end is small files. The sort is stable: within a file, and among
    files of one rank, the collected order is kept."""
    files = [item.nodeid.split("::")[0] for item in items]
    long_files = {f for f, item in zip(files, items) if item.get_closest_marker("long")}
    counts = collections.Counter(files)
    rank = {id(item): (f not in long_files, -counts[f]) for f, item in zip(files, items)}
    items.sort(key=lambda item: rank[id(item)])
