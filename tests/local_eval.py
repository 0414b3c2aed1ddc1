"""`rvlab eval --runs 2 --tasks 1 --jobs 2 --llm scripted --json` with the local engine, run once per test
session and shared: tests/test_runs_eval.py asserts what it made (two independent runs in parallel, then one
report), tests/test_runs_eval_ray.py compares the Ray engine's evaluation with it. Each ran its own: two rvlab
children that each import torch and load the embedding model (about 12 s of CPU apiece), the same result
every time. The evaluation's parent runs in the test's process (its children are real processes, as the local
engine starts them); made under tests/session_share.py's lock by whichever file asks first.

A user of the result reads it and never writes to it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest
from inprocess import run_rvlab, without_rvlab_settings
from session_share import made_once

RUNS, TASKS = 2, 1


def eval_args(home: Path, out: Path) -> list[str]:
    """An evaluation of RUNS runs of TASKS curriculum tasks each, scripted stand-in, both runs at once."""
    return ["--home", str(home), "eval", "--runs", str(RUNS), "--tasks", str(TASKS), "--llm", "scripted",
            "--jobs", str(RUNS), "--out", str(out), "--json"]


@dataclass(frozen=True)
class LocalEval:
    """What the evaluation exited with, printed, and where it wrote (`out_dir`)."""

    code: int
    out: str
    err: str
    out_dir: Path

    @property
    def data(self) -> dict:
        return json.loads(self.out)  # exactly one JSON document on stdout, or this fails


def local_eval(factory: pytest.TempPathFactory) -> LocalEval:
    """The local two-run evaluation: made here if no process of this session has made it yet."""
    env = without_rvlab_settings()  # the defaults, whatever the environment running the tests sets
    key = (json.dumps(eval_args(Path("HOME"), Path("OUT"))).encode(), json.dumps(sorted(env)).encode())

    def evaluate(where: Path) -> dict:
        code, out, err = run_rvlab(eval_args(where / "home", where / "eval"), env)
        return {"code": code, "out": out, "err": err}

    where, made = made_once(factory, "local-eval", key, evaluate)
    return LocalEval(made["code"], made["out"], made["err"], where / "eval")
