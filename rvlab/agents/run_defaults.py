"""Mend run()'s defaults where they contradict the task's values: a code mistake whose intent is not in doubt.

The loop runs a skill as `run(robot)`, so its defaults are the task's arguments. When the sub-goals give
run()'s keyword parameters with this task's values (`Decomposition.parameters`, the line the planner shows)
and the model's run() declares one of them with a literal default of the same kind but another value, the
skill would move the wrong object or go to the wrong spot. There is no reading in which the other value is
meant: the values are computed from the task's checks, and the prompt says to use them as the defaults.

Measured with qwen2.5-coder:1.5b on held-out tasks: it copied the planner example's module with the example's
defaults (top_cube="cube_red", bottom_cube="cube_green") over the values the sub-goals listed, so a task "the
green cube on the red one" put the red cube on the green one, and the same defaults came back on the retry.

Only the model's code is mended (`Planner.plan`); code a person edits is validated as written. Only literal
defaults of the same kind are replaced (a name by a name, a list by a list), in place, every other byte kept;
each mend is one line, shown with the attempt and kept in its record.
"""

from __future__ import annotations

import ast
import json
import math
from typing import Any, Mapping

from rvlab.skillcode import CodeUnparsable, SkillCode, code_of

CLOSE = 1e-4
"""Numbers within this of the task's value are the same value written with other rounding (not mended)."""


def parameter_values(parameters: str) -> dict[str, Any]:
    """`cube_names=["a"], targets=[[0.5, 0.1, 0.025]]` (the sub-goals' run() line) -> its keyword values; {}
    for text that is not such a list of literal keyword arguments."""
    if not parameters.strip():
        return {}
    try:
        node = ast.parse(f"f({parameters})", mode="eval").body
        assert isinstance(node, ast.Call)
        return {k.arg: ast.literal_eval(k.value) for k in node.keywords if k.arg}
    except (SyntaxError, ValueError, AssertionError):
        return {}


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, abs_tol=CLOSE)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _kind(value: Any, numbers: bool = False) -> str | None:
    if isinstance(value, str):
        return "name"
    if isinstance(value, (list, tuple)):
        return "list"
    if numbers and isinstance(value, (int, float)) and not isinstance(value, bool):
        return "number"
    return None


def _offset(lines: list[str], line: int, col: int) -> int:
    """Character offset of (1-based line, UTF-8 byte column) in the source."""
    return sum(len(text) for text in lines[:line - 1]) + len(lines[line - 1].encode("utf-8")[:col].decode("utf-8"))


def mend_run_defaults(source: str | SkillCode, values: Mapping[str, Any],
                      numbers: bool = False) -> tuple[str, list[str]]:
    """`source` with every literal run() default that `values` gives another value of the same kind replaced by
    that value, and one line per mend; `source` unchanged (and no lines) when nothing contradicts the values
    or the code does not parse. Names and lists are mended always; a number only with `numbers`, for values
    that are one move's figures (a joint's travel, a turn's angle: `Decomposition.move_figures`), where a
    number has no other meaning. Why: the 1.5B model copied the turn example whole, its default angle too, and
    turned the cube by that instead of the angle the prompt gave."""
    if not values:
        return (source.source if isinstance(source, SkillCode) else source), []
    try:
        code = code_of(source)
    except CodeUnparsable:
        return str(source), []
    source = code.source
    run = next((r for r in code.runs if not r.is_async), None)
    if run is None:
        return source, []
    lines = source.splitlines(keepends=True)
    edits: list[tuple[int, int, str]] = []
    notes: list[str] = []
    for param in run.params:
        node = param.default_node
        if param.name not in values or node is None or not param.is_literal:
            continue  # no default, or one computed on purpose
        current, wanted = param.literal, values[param.name]
        if _kind(current, numbers) is None or _kind(current, numbers) != _kind(wanted, numbers) or \
                _same(current, wanted):
            continue
        start = _offset(lines, node.lineno, node.col_offset)
        end = _offset(lines, node.end_lineno or node.lineno, node.end_col_offset or node.col_offset)
        text = json.dumps(wanted)
        edits.append((start, end, text))
        notes.append(f"run()'s default {param.name}={source[start:end]} is not this task's value: set to "
                     f"{param.name}={text} (the sub-goals' run() keyword parameters)")
    for start, end, text in sorted(edits, reverse=True):
        source = source[:start] + text + source[end:]
    return source, notes
