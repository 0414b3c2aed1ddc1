"""`rvlab ARGS` run in the test's own process, for tests that run many library commands: the embedding model
loads once instead of once per command (a subprocess each costs seconds, tens on a busy machine)."""

from __future__ import annotations

import contextlib
import io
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


def run_rvlab(args: list[str], env: dict[str, str] | None = None) -> tuple[int, str, str]:
    """`rvlab ARGS` in this process with `env` added to the environment for the call: (exit code, stdout, stderr).

    For replays and runs that a module-scoped fixture makes (no capsys there). What a subprocess would cost on
    top is importing torch and loading the embedding model again: about 8 s of CPU a run, many minutes over the
    suite; here the process-wide model loads once. rvlab reads sys.stdout and sys.stderr at call time, so the
    redirection catches all it prints."""
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch:
        for name, value in (env or {}).items():
            patch.setenv(name, value)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(args))
            except SystemExit as exc:  # argparse's errors
                code = exc.code if isinstance(exc.code, int) else 1
    return code, out.getvalue(), err.getvalue()
