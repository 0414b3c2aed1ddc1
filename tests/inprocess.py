"""`rvlab ARGS` run in the test's own process, for tests that run many library commands: the embedding model
loads once instead of once per command (a subprocess each costs seconds, tens on a busy machine)."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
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


def run_rvlab(args: list[str], env: dict[str, str | None] | None = None) -> tuple[int, str, str]:
    """`rvlab ARGS` in this process with `env` added to the environment for the call (a None value unsets the
    variable for the call): (exit code, stdout, stderr).

    For replays and runs that a module-scoped fixture makes (no capsys there). What a subprocess would cost on
    top is importing torch and loading the embedding model again: about 8 s of CPU a run, many minutes over the
    suite; here the process-wide model loads once. rvlab reads sys.stdout and sys.stderr at call time, so the
    redirection catches all it prints.

    The streams are what a child with piped output has (UTF-8; stdout strict, stderr backslashreplace), so text
    that would crash a real process's print (a lone surrogate on stdout) crashes here too, not only in a child;
    what they took is read back with backslashreplace, as `subprocess.run(..., errors="backslashreplace")`."""
    out, err = _piped("strict"), _piped("backslashreplace")
    with pytest.MonkeyPatch.context() as patch:
        for name, value in (env or {}).items():
            if value is None:
                patch.delenv(name, raising=False)
            else:
                patch.setenv(name, value)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(args))
            except SystemExit as exc:  # argparse's errors
                code = exc.code if isinstance(exc.code, int) else 1
    return code, _taken(out), _taken(err)


def _piped(errors: str) -> io.TextIOWrapper:
    """A text stream like a child process's piped stdout or stderr, over memory."""
    return io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors=errors, write_through=True)


def _taken(stream: io.TextIOWrapper) -> str:
    stream.flush()
    return stream.buffer.getvalue().decode("utf-8", errors="backslashreplace")


def completed(args: list[str], env: dict[str, str | None] | None = None) -> subprocess.CompletedProcess:
    """`run_rvlab` with the answer shaped as `subprocess.run`'s, for tests written against a child process that
    are about what rvlab does, not about the process: the same assertions, without a child's seconds of
    importing torch and loading the embedding model."""
    code, out, err = run_rvlab(args, env)
    return subprocess.CompletedProcess(["rvlab", *args], code, out, err)


def without_rvlab_settings() -> dict[str, str | None]:
    """An `env` for `run_rvlab` that unsets every RVLAB_ variable and reads no config file: the defaults."""
    return {name: None for name in os.environ if name.startswith("RVLAB_")} | {"RVLAB_CONFIG": os.devnull}
