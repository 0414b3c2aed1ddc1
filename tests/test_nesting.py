"""rvlab.nesting: JSON and TOML from people parse with a bound on depth, so a document nested thousands of
levels deep is a ValueError (each caller's one line), never a RecursionError."""

from __future__ import annotations

import json
import tomllib

import pytest

from rvlab.nesting import MAX_DEPTH, NestingError, depth, loads_json, loads_toml

DEEP = 5000


def test_depth_counts_levels_without_recursing():
    assert depth(1) == 0 and depth([]) == 1 and depth({"a": [1, {"b": []}]}) == 4
    value: list = []
    for _ in range(DEEP):
        value = [value]
    assert depth(value) > MAX_DEPTH  # stops counting past the limit, at any depth


@pytest.mark.parametrize("loads, text", [
    (loads_json, "[" * DEEP + "]" * DEEP),
    (loads_json, '{"a": ' * DEEP + "1" + "}" * DEEP),
    (loads_toml, "x = " + "[" * DEEP + "]" * DEEP),
    (loads_toml, "x = " + "{a = " * DEEP + "1" + "}" * DEEP),
    (loads_json, "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)),  # parses, but deeper than anything may be
])
def test_too_deep_is_a_value_error(loads, text):
    with pytest.raises(NestingError):
        loads(text)
    assert issubclass(NestingError, ValueError)


def test_documents_within_the_limit_parse_as_before():
    text = "[" * MAX_DEPTH + "]" * MAX_DEPTH
    assert loads_json(text) == json.loads(text)
    toml = 'name = "x"\n[[tasks]]\nchecks = [{check = "stack", objs = ["a", "b"]}]\n'
    assert loads_toml(toml) == tomllib.loads(toml)
    with pytest.raises(json.JSONDecodeError):
        loads_json("[1,")
    with pytest.raises(tomllib.TOMLDecodeError):
        loads_toml("[x")
