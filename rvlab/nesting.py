"""JSON and TOML that people hand rvlab (task files, scene files, `--kwargs`, `--checks`, rvlab.toml), parsed
with a bound on how deeply values nest.

Why: a document nested a few thousand levels deep (`[[[[...]]]]`) makes `json.loads` and `tomllib.loads` raise
RecursionError, which is no ValueError, so it escaped every caller's one-line error as a traceback; one nested
a few hundred levels parses, then overflows whatever walks it next (validation, `repr`, the sandbox protocol).
No rvlab input needs more than a few levels, so anything deeper than MAX_DEPTH is refused here, once, as a
ValueError each caller already words as its own one line (naming the file or the flag).
"""

from __future__ import annotations

import json
import tomllib
from typing import Any, Callable

MAX_DEPTH = 32
"""Levels of lists and tables a value may nest (a task file's checks need four)."""


class NestingError(ValueError):
    """A document nested deeper than MAX_DEPTH levels; the message says so and names the limit."""

    def __init__(self) -> None:
        super().__init__(f"nested more than {MAX_DEPTH} levels deep (lists or tables inside each other)")


def depth(value: Any) -> int:
    """How many levels of lists, tuples and dicts `value` nests (a scalar: 0), walked without recursion so any
    depth can be measured."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, level = stack.pop()
        children = item.values() if isinstance(item, dict) else item if isinstance(item, (list, tuple)) else None
        if children is None:
            continue
        deepest = max(deepest, level)
        if deepest > MAX_DEPTH:
            return deepest
        stack.extend((child, level + 1) for child in children)
    return deepest


def _bounded(parse: Callable[[str], Any], text: str) -> Any:
    """`parse(text)`, with RecursionError and anything deeper than MAX_DEPTH turned into NestingError."""
    try:
        value = parse(text)
    except RecursionError:
        raise NestingError() from None
    if depth(value) > MAX_DEPTH:
        raise NestingError()
    return value


def loads_json(text: str) -> Any:
    """`json.loads` bounded in depth; raises json.JSONDecodeError or NestingError (both ValueError)."""
    return _bounded(json.loads, text)


def loads_toml(text: str) -> dict[str, Any]:
    """`tomllib.loads` bounded in depth; raises tomllib.TOMLDecodeError or NestingError (both ValueError)."""
    return _bounded(tomllib.loads, text)


__all__ = ["MAX_DEPTH", "NestingError", "depth", "loads_json", "loads_toml"]
