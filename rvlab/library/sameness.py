"""One skill per behaviour: is a newly verified skill a library skill again, with other defaults?

Why: a learner that stores every verified skill fills its library with near-copies (`place_cube_at@2` differing
from `@1` only in a default target), and retrieval then shows the planner the same skill twice instead of two
different ones. A skill's behaviour is its code with what only sets the defaults taken out: SKILL_METADATA
(name, description, tags), the default values of run()'s keyword parameters, docstrings and comments. Two skills
whose code is then identical make the same calls with the same parameters: one is enough, and the first stays.

API: `behaviour_key(source) -> str | None` (None when the code does not parse), and
`same_behaviour(library, source) -> SkillRecord | None` (the library skill that does what `source` does).
"""

from __future__ import annotations

import ast
from typing import Any

_DEFAULT = ast.Constant(value="<default>")


class _StripDefaults(ast.NodeTransformer):
    """Blank what only sets defaults or describes: metadata, run()'s defaults, docstrings."""

    def visit_Module(self, node: ast.Module) -> ast.AST:
        node.body = [s for s in node.body if not _is_metadata(s) and not _is_docstring(s)]
        self.generic_visit(node)
        return node

    def visit_FunctionDef(self, node: ast.FunctionDef) -> ast.AST:
        if node.name == "run":
            node.args.defaults = [_DEFAULT for _ in node.args.defaults]
            node.args.kw_defaults = [None if d is None else _DEFAULT for d in node.args.kw_defaults]
        node.body = [s for s in node.body if not _is_docstring(s)] or [ast.Pass()]
        self.generic_visit(node)
        return node


def _is_metadata(stmt: ast.stmt) -> bool:
    targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target] if isinstance(stmt, ast.AnnAssign) else []
    return any(isinstance(t, ast.Name) and t.id == "SKILL_METADATA" for t in targets)


def _is_docstring(stmt: ast.stmt) -> bool:
    return isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant) and isinstance(stmt.value.value, str)


def behaviour_key(source: str) -> str | None:
    """The code without its defaults and descriptions, as a canonical dump (comments never reach the AST)."""
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError):
        return None
    return ast.dump(_StripDefaults().visit(tree), annotate_fields=False, include_attributes=False)


def same_behaviour(library: Any, source: str) -> Any | None:
    """The latest version of a library skill whose behaviour equals `source`'s, or None. Seed skills count
    too: a verified copy of a seed skill with other defaults is that seed skill."""
    key = behaviour_key(source)
    if key is None:
        return None
    for record in library.list():
        try:
            other = library.source(record.ref)
        except Exception:  # an unreadable skill file is doctor's business, not a match
            continue
        if other is not None and behaviour_key(other) == key:
            return record
    return None
