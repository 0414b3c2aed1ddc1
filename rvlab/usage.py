"""What the command handlers share with `cli.py`: the usage error and the flags' settings layer.

A leaf (it imports nothing from rvlab): `cli.py` dispatches to the handlers in the packages (`rvlab.*.commands`,
`headless`, `bench`, ...), and they raise `UsageError` and read `settings_overrides` from here, so neither side
imports the other.
"""

from __future__ import annotations

import argparse


class UsageError(Exception):
    """Bad command-line input; printed as `rvlab: error: ...` with exit status 2."""


# (flag, argparse dest, dotted settings key): CLI flags are the last settings layer
FLAG_SETTINGS = (
    ("--home", "home", "home"),
    ("--library", "library", "library.path"),
    ("--qdrant-url", "qdrant_url", "library.qdrant_url"),
    ("--llm", "llm", "llm.backend"),
    ("--model", "model", "llm.model"),
    ("--record", "record", "llm.record"),
    ("--replay", "replay", "llm.replay"),
    ("--scene", "scene", "sim.scene"),
    ("--seed", "seed", "sim.seed"),
    ("--speed", "speed", "sim.speed"),
    ("--retries", "retries", "loop.retries"),
    ("--tasks", "tasks", "loop.tasks"),
    ("--min-success", "min_success", "loop.min_success"),
    ("--task-file", "task_file", "loop.task_file"),
    ("--no-store", "no_store", "loop.store"),
)


def settings_overrides(args: argparse.Namespace) -> dict:
    """Map CLI flags to dotted settings keys (the last layer)."""
    overrides = {key: getattr(args, dest, None) for _, dest, key in FLAG_SETTINGS}
    overrides["loop.store"] = False if overrides["loop.store"] else None
    return overrides
