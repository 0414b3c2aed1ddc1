"""The calls that do a whole task, read from its decomposition: what direct reuse runs, and what re-verification
calls a skill with on a new layout.

Why here, below the loop: `rvlab.loop.direct_reuse` runs these calls as an attempt with no planner call, and
`rvlab.tasks.reverify` (which must not import the loop) re-targets a stored skill to a seeded layout by asking
the same question, so a skill is verified with the arguments the loop would give it there, not with the
defaults of the layout it was learned on.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from typing import Any

from rvlab.agents.subgoals import SEED_PLACE, Decomposition

__all__ = ["Call", "covering_calls", "parse_call"]


@dataclass(frozen=True)
class Call:
    """One `skills.call(NAME, kw=literal, ...)` of the decomposition: the skill and its literal arguments."""

    skill: str
    kwargs: tuple[tuple[str, Any], ...]


def parse_call(text: str) -> Call | None:
    """`skills.call("x", a=1, b=[2])` -> Call("x", (("a", 1), ("b", [2]))); None for anything else (a call whose
    arguments are not all keyword literals cannot be made from run()'s defaults)."""
    try:
        node = ast.parse(text.strip(), mode="eval").body
    except SyntaxError:
        return None
    if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "call"
            and isinstance(node.func.value, ast.Name) and node.func.value.id == "skills"):
        return None
    if len(node.args) != 1 or not isinstance(node.args[0], ast.Constant) or not isinstance(node.args[0].value, str):
        return None
    kwargs: list[tuple[str, Any]] = []
    for kw in node.keywords:
        if kw.arg is None:
            return None
        try:
            kwargs.append((kw.arg, ast.literal_eval(kw.value)))
        except ValueError:
            return None
    return Call(node.args[0].value, tuple(kwargs))


def covering_calls(decomposition: Decomposition) -> list[Call] | None:
    """The calls that do the whole task, in order (joint moves before the placements, the placements, joint moves
    after them), or the one call that does all of it, its moves included (a composite learned on a task of this
    kind: `whole_moves`); None when a joint move, push or turn has no learned skill that makes it, when nothing
    in the task is a learned skill's (placements the seed skill alone covers), or when something is left to the
    model (notes say what the steps cannot express). A placement only the seed skill covers is its seed call
    beside the learned steps: the call the planner is shown for it, so a task whose fixtures, pushes and turns
    the library learned needs no planner call to write it (Voyager's composition of what was learned)."""
    d = decomposition
    if d.whole_moves and not d.undone():
        whole = parse_call(d.whole_call)
        return [whole] if whole is not None else None
    if not (d.subgoals or d.joints or d.pushes or d.turns) or d.undone():
        return None
    if d.whole_call and not (d.joints or d.pushes or d.turns):
        whole = parse_call(d.whole_call)
        return [whole] if whole is not None else None
    moves = [*d.joints, *d.pushes, *d.turns]
    if any(not s.call for s in d.subgoals) or any(not m.call for m in moves):
        return None
    if not moves and all(s.covered_by == SEED_PLACE for s in d.subgoals):
        return None  # nothing learned in it: the seed skill's placements are the planner's to write
    calls = [parse_call(s.call) for s in d.subgoals]
    if any(c is None or c.skill != s.covered_by for c, s in zip(calls, d.subgoals)):
        return None
    before = [parse_call(j.call) for j in d.joints if j.when == "before"]
    after = [parse_call(j.call) for j in d.joints if j.when != "before"]
    # a pushed object first (a placement's target may be set against where it ends), a turn after its placement
    steps = before + [parse_call(p.call) for p in d.pushes] + calls + [parse_call(t.call) for t in d.turns] + after
    return None if any(c is None for c in steps) else [c for c in steps if c is not None]
