"""The scripted stand-in's deliberate faults (`settings.llm.scripted_faults`), so the loop's repair paths run.

Separate because they are the one place the stand-in answers wrongly on purpose: `bug_first` misspells an object
name in a task's first planned skill (validation, reflection and retry run), `miss_first` moves its first
target 4 cm (it runs, the checks fail), and `wrong_verdict` (applied by the critic's answer in
rvlab.agents.llm.scripted_answers) says success when the numbers say failure.
"""

from __future__ import annotations

from typing import Any, Mapping

from rvlab.agents.llm.scripted_code import py

FAULTS = ("bug_first", "miss_first", "wrong_verdict")


def _misspell(name: str) -> str:
    return name[:-2] + name[-1] + name[-2] if len(name) > 2 and name[-1] != name[-2] else name + "x"


def inject_bug(params: dict[str, Any], obs: Mapping[str, Any]) -> dict[str, Any]:
    """Misspell the first object name among the defaults (what a small model does)."""
    objects = set(obs.get("objects") or {})
    out = dict(params)
    for key, value in out.items():
        if isinstance(value, str) and value in objects:
            out[key] = _misspell(value)
            return out
        if isinstance(value, list):
            for i, item in enumerate(value):
                if isinstance(item, str) and item in objects:
                    out[key] = value[:i] + [_misspell(item)] + value[i + 1:]
                    return out
                if isinstance(item, list) and item and isinstance(item[0], str) and item[0] in objects:
                    out[key] = value[:i] + [[_misspell(item[0])] + item[1:]] + value[i + 1:]
                    return out
    return out


def fault_lines(params: Mapping[str, Any], faulty: Mapping[str, Any]) -> str:
    """The faults as run()'s first lines, rebinding a parameter to its faulty value. In the body, not the
    defaults: the planner mends defaults that contradict the task's sub-goals (agents.run_defaults), and a
    fault must reach validation or the sandbox to exercise the repair paths."""
    return "".join(f"    {key} = {py(value)}  # the stand-in's deliberate fault\n"
                   for key, value in faulty.items() if params.get(key) != value)


def _shift_first_xy(value: Any, dx: float) -> tuple[Any, bool]:
    """Copy of `value` with the first [x, y] pair found moved by dx in x (depth-first)."""
    if isinstance(value, list):
        if len(value) in (2, 3) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return [round(value[0] + dx, 4), *value[1:]], True
        out = list(value)
        for i, item in enumerate(out):
            shifted, done = _shift_first_xy(item, dx)
            if done:
                out[i] = shifted
                return out, True
    return value, False


def inject_miss(params: dict[str, Any]) -> dict[str, Any]:
    """Move the first target 4 cm off in x: code that runs fine but misses (checks fail, reflection runs)."""
    out = dict(params)
    for key, value in out.items():
        shifted, done = _shift_first_xy(value, 0.04)
        if done:
            out[key] = shifted
            return out
    return out
