"""`rvlab ARGS` run in the test's own process, for tests that run many library commands: the embedding model
loads once instead of once per command (a subprocess each costs seconds, tens on a busy machine)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import pytest

from rvlab.cli import main

Run = Callable[..., tuple[int, str, str]]


def in_process_rvlab(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> Run:
    """A runner `run(home, *args) -> (exit code, stdout, stderr)`, with no user config file."""
    monkeypatch.setenv("RVLAB_CONFIG", os.devnull)

    def run(home: Path, *args: str) -> tuple[int, str, str]:
        capsys.readouterr()
        code = main(["--home", str(home), *args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run
