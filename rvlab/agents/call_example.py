"""The planner's example cut to the calls it makes, for tasks whose sub-goals already name every call.

Why: when rvlab's solver has computed every step and the call that makes it (`Decomposition`), what is left to the
model is putting those calls into run() with the task's values as defaults. The full examples also write
SKILL_METADATA and a result check, and a small model copies them: the 1.5B model's replies on such tasks were
200-300 generated tokens (20-30 s on this CPU), of which the name, the description (the task's own text copied)
and the check were half. rvlab derives the name and description when a module has none
(`naming.complete_metadata`), and the task's checks judge the result, so neither needs generating: the example
cut to its calls asks for the lines that do the work and nothing else.

The cut is made on any example's source (a hand-written one, the composition template, a user's own), so it
names no task: the module without SKILL_METADATA, run()'s statements up to its last `skills.call`, then
`return True`; `robot.log` lines (the skill called logs its own failure) and an import the rest no longer uses
are dropped. An example whose run() calls no skill (a robot
motion written out) is no cut example: None.
"""

from __future__ import annotations

import ast

from rvlab.agents.subgoals import Decomposition
from rvlab.skillcode import CodeUnparsable, parse_code


def names_every_call(decomposition: Decomposition | None) -> bool:
    """Whether the sub-goals (and the joint moves, pushes and turns) give the call that makes every step, and
    nothing of the task is left to the model's code (no note on what the steps cannot express)."""
    d = decomposition
    if d is None or d.undone():
        return False
    moves = [*d.joints, *d.pushes, *d.turns]
    if not (d.subgoals or moves):
        return False
    return all(s.call for s in d.subgoals) and all(m.call for m in moves)


def _lines_of(node: ast.stmt) -> range:
    first = min([node.lineno] + [d.lineno for d in getattr(node, "decorator_list", [])])
    return range(first, (node.end_lineno or node.lineno) + 1)


def _is_log(stmt: ast.stmt) -> bool:
    call = stmt.value if isinstance(stmt, ast.Expr) else None
    return (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute) and call.func.attr == "log"
            and isinstance(call.func.value, ast.Name) and call.func.value.id == "robot")


def _log_lines(statements: list[ast.stmt]) -> set[int]:
    """The lines of `robot.log(...)` statements inside blocks that hold something else too: the skill called
    logs its own failure, and a block never ends up empty."""
    out: set[int] = set()
    for stmt in statements:
        for node in ast.walk(stmt):
            for block in (getattr(node, "body", None), getattr(node, "orelse", None)):
                if isinstance(block, list) and any(not _is_log(s) for s in block if isinstance(s, ast.stmt)):
                    out |= {n for s in block if isinstance(s, ast.stmt) and _is_log(s) for n in _lines_of(s)}
    return out


def calls_only(source: str) -> str | None:
    """`source` (an example module) as the lines that make its calls: see the module's docstring. None when it
    does not parse, has no run(), or its run() calls no skill. Read through `rvlab.skillcode`, the one model of
    a skill's code (its run(), its SKILL_METADATA statements, its `skills.call`s)."""
    try:
        code = parse_code(source)
    except CodeUnparsable:
        return None
    run = code.run.node if code.run is not None else None
    if run is None:
        return None
    call_lines = {c.line for c in code.calls}
    last = max((i for i, stmt in enumerate(run.body) if call_lines & set(_lines_of(stmt))), default=None)
    if last is None:
        return None
    lines = source.splitlines()
    kept = run.body[:last + 1]
    dropped = _log_lines(kept)
    body = [lines[n - 1] for stmt in kept for n in _lines_of(stmt) if n not in dropped]
    if not isinstance(kept[-1], ast.Return):
        body.append(" " * kept[0].col_offset + "return True")
    function = "\n".join(lines[run.lineno - 1:kept[0].lineno - 1] + body)
    metadata = {id(d.node) for d in code.metadata_decls}
    module: list[str] = []
    for node in code.tree.body:
        if node is run:
            module.append(function)
        elif id(node) in metadata:
            continue
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [(a.asname or a.name).split(".")[0] for a in node.names]
            if any(_uses(function, name) for name in names):
                module.append("\n".join(lines[n - 1] for n in _lines_of(node)))
        else:
            module.append("\n".join(lines[n - 1] for n in _lines_of(node)))
    return "\n\n".join(module).strip() + "\n"


def _uses(code: str, name: str) -> bool:
    try:
        tree = ast.parse(code)
    except SyntaxError:
        return True
    return any(isinstance(n, ast.Name) and n.id == name for n in ast.walk(tree))
