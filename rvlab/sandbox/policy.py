"""The language policy for skill code: RestrictedPython compile plus our stricter rules, and run()'s keywords.

RestrictedPython rewrites attribute access, subscripts, iteration, writes and printing into calls to guard
functions (supplied at run time by `guards.py`). On top of its rules this policy

* allows `import math` only,
* rejects class definitions, generators (`yield`), `global`/`nonlocal`, and names of host-stopping or
  introspective builtins (`BaseException`, `SystemExit`, `type`, `open`, `globals`, ...) with a message that says
  what to use instead,
* injects a `_step_()` call at the top of every `while` body and function body, a `_steph_()` (which
  costs more: exceptions are expensive, and exponential try/finally recursion must hit the budget quickly)
  at the top of every `except` handler and `finally` block, and wraps lambda bodies. Iteration is counted by `_getiter_`. The step counter is what turns
  `while True:` into a readable "infinite loop at line N"; because the check sits at the top of every handler,
  a bare `except:` that swallows the budget error raises it again on its first statement.

Why not `sys.settrace`: CPython turns tracing off for good when a trace function raises, so a bare `except:`
around the loop would silently disable the budget. Instrumenting the AST has no such hole and is cheaper.

This module only imports `ast`, RestrictedPython and `rvlab.skillcode` (plain `ast` too), so the worker can
import it quickly. What a skill declares (run()'s keywords, its name) is read through `rvlab.skillcode`, the one
model of a skill's code; the static validation that the planner and the library ask for before anything runs is
`rvlab.sandbox.validation`.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from types import CodeType

from RestrictedPython import compile_restricted_exec
from RestrictedPython.transformer import RestrictingNodeTransformer, copy_locations

from rvlab.skillcode import CodeUnparsable, parse_code, valid_skill_name

MAX_SOURCE_CHARS = 200_000
MAX_SOURCE_BYTES = 4 * MAX_SOURCE_CHARS  # UTF-8 takes at most 4 bytes a character: a bigger file is too long
ALLOWED_IMPORTS = ("math",)
STEP_FUNC = "_step_"
STEP_VALUE_FUNC = "_stepv_"
STEP_HANDLER_FUNC = "_steph_"  # at the top of except/finally blocks: handling an exception costs more steps

# Names skill code may not even mention, with what to do instead.
FORBIDDEN_NAMES: dict[str, str] = {
    "BaseException": "catch `Exception` (or a specific error such as ValueError) instead",
    "SystemExit": "return False from run() to report failure",
    "KeyboardInterrupt": "catch `Exception` instead",
    "GeneratorExit": "generators are not available in skills",
    "exit": "return from run() instead",
    "quit": "return from run() instead",
    "open": "skills cannot use files; use the robot API",
    "globals": "pass values as arguments instead",
    "locals": "pass values as arguments instead",
    "vars": "use a dict instead",
    "dir": "see the robot API list in the prompt",
    "type": "use isinstance(x, float) to test a type",
    "object": "use dicts to hold data",
    "super": "class definitions are not allowed",
    "classmethod": "class definitions are not allowed",
    "staticmethod": "class definitions are not allowed",
    "property": "class definitions are not allowed",
    "setattr": "store values in a dict instead",
    "delattr": "store values in a dict instead",
    "compile": "skills cannot create code",
    "memoryview": "use lists",
    "bytearray": "use lists",
    "input": "skills cannot read input; take keyword arguments in run()",
    "help": "not available in skills",
    "breakpoint": "not available in skills",
}


class PolicyError(Exception):
    """The source does not compile under the sandbox policy. `problems` are (line, message) pairs."""

    def __init__(self, problems: list[tuple[int | None, str]]):
        self.problems = problems
        super().__init__("; ".join(f"line {ln}: {msg}" if ln else msg for ln, msg in problems))

    @property
    def line(self) -> int | None:
        return self.problems[0][0] if self.problems else None


def _step_call(node: ast.AST, func: str = STEP_FUNC) -> ast.Expr:
    call = ast.Expr(value=ast.Call(func=ast.Name(func, ast.Load()), args=[], keywords=[]))
    copy_locations(call, node)
    return call


def _insert_step(body: list[ast.stmt], node: ast.AST, skip_docstring: bool = False, func: str = STEP_FUNC) -> None:
    index = 0
    if (skip_docstring and body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)):
        index = 1
    body.insert(index, _step_call(node, func))


class SkillPolicy(RestrictingNodeTransformer):
    """RestrictedPython's transformer with the skill rules described in the module docstring."""

    def visit_Import(self, node: ast.Import) -> ast.AST:
        for alias in node.names:
            if alias.name not in ALLOWED_IMPORTS:
                self.error(node, f"import of {alias.name!r} is not allowed; only `import math` is available "
                                 "(the robot is the `robot` argument of run(), other skills are `skills.call(...)`)")
        return super().visit_Import(node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> ast.AST:
        if node.module not in ALLOWED_IMPORTS or node.level:
            self.error(node, f"import from {node.module or '.'!r} is not allowed; only `import math` or "
                             "`from math import ...` is available")
        return super().visit_ImportFrom(node)

    def visit_ClassDef(self, node: ast.ClassDef) -> ast.AST:
        self.error(node, "class definitions are not allowed in skills; use functions and dicts")
        return node

    def visit_Yield(self, node: ast.Yield) -> ast.AST:
        self.error(node, "generators (`yield`) are not allowed in skills; build and return a list instead")
        return node

    def visit_YieldFrom(self, node: ast.YieldFrom) -> ast.AST:
        return self.visit_Yield(node)  # type: ignore[arg-type]

    def visit_Global(self, node: ast.Global) -> ast.AST:
        self.error(node, "`global` is not allowed in skills; pass values as arguments and return results")
        return node

    def visit_Nonlocal(self, node: ast.Nonlocal) -> ast.AST:
        self.error(node, "`nonlocal` is not allowed in skills; pass values as arguments and return results")
        return node

    def visit_Module(self, node: ast.Module) -> ast.AST:
        # Names the skill binds itself (a variable called `type` or `dir`) are its own business.
        self.bound_names: set[str] = set()
        for sub in ast.walk(node):
            if isinstance(sub, ast.Name) and not isinstance(sub.ctx, ast.Load):
                self.bound_names.add(sub.id)
            elif isinstance(sub, ast.arg):
                self.bound_names.add(sub.arg)
            elif isinstance(sub, (ast.FunctionDef, ast.ClassDef)):
                self.bound_names.add(sub.name)
            elif isinstance(sub, ast.alias):
                self.bound_names.add(sub.asname or sub.name)
        return super().visit_Module(node)

    def visit_Name(self, node: ast.Name) -> ast.AST:
        hint = FORBIDDEN_NAMES.get(node.id)
        if hint is not None and node.id not in getattr(self, "bound_names", ()):
            self.error(node, f"{node.id!r} is not available in skills; {hint}")
        return super().visit_Name(node)

    def visit_While(self, node: ast.While) -> ast.AST:
        node = super().visit_While(node)
        _insert_step(node.body, node)
        return node

    def visit_FunctionDef(self, node: ast.FunctionDef) -> ast.AST:
        node = super().visit_FunctionDef(node)
        _insert_step(node.body, node, skip_docstring=True)
        return node

    def visit_ExceptHandler(self, node: ast.ExceptHandler) -> ast.AST:
        node = super().visit_ExceptHandler(node)
        _insert_step(node.body, node, func=STEP_HANDLER_FUNC)
        return node

    def visit_Try(self, node: ast.Try) -> ast.AST:
        node = super().visit_Try(node)
        if node.finalbody:
            _insert_step(node.finalbody, node.finalbody[0], func=STEP_HANDLER_FUNC)
        return node

    def visit_Lambda(self, node: ast.Lambda) -> ast.AST:
        node = super().visit_Lambda(node)
        wrapped = ast.Call(func=ast.Name(STEP_VALUE_FUNC, ast.Load()), args=[node.body], keywords=[])
        copy_locations(wrapped, node.body)
        node.body = wrapped
        return node


_LINE_RE = re.compile(r"^Line (\d+|None): (.*)$", re.S)


def _problem(message: str) -> tuple[int | None, str]:
    match = _LINE_RE.match(message)
    if not match:
        return None, message
    line = None if match.group(1) == "None" else int(match.group(1))
    return line, match.group(2).strip()


def compile_skill(source: str, skill: str = "skill") -> CodeType:
    """Compile `source` under the policy; raise PolicyError naming each offending line.

    The filename `<skill:NAME>` is how the worker finds the skill frames in a traceback.
    """
    if not isinstance(source, str):
        raise PolicyError([(None, "skill source must be text")])
    if len(source) > MAX_SOURCE_CHARS:
        raise PolicyError([(None, f"skill source is {len(source)} characters; the limit is {MAX_SOURCE_CHARS}")])
    surrogate = _lone_surrogate(source)
    if surrogate is not None:
        line, char = surrogate
        raise PolicyError([(line, f"the code contains U+{ord(char):04X}, a lone surrogate that UTF-8 cannot hold "
                                  f"(it cannot be compiled or stored); write it as an escape such as "
                                  f"'\\u{ord(char):04x}' inside a string, or remove it")])
    try:
        result = compile_restricted_exec(source, filename=f"<skill:{skill}>", policy=SkillPolicy)
    except (RecursionError, MemoryError):
        raise PolicyError([(None, "skill source is nested too deeply to compile; simplify the expressions")]) from None
    except (SyntaxError, ValueError, TypeError) as exc:  # e.g. null bytes, odd encodings
        raise PolicyError([(getattr(exc, "lineno", None), f"{type(exc).__name__}: {exc}")]) from None
    if result.errors or result.code is None:
        problems = [_problem(e) for e in result.errors] or [(None, "the source did not compile")]
        raise PolicyError(_with_code_lines(source, problems))
    return result.code


def _lone_surrogate(source: str) -> tuple[int, str] | None:
    """(line, character) of the first lone surrogate in `source`, or None when UTF-8 can encode it all."""
    try:
        source.encode("utf-8")
        return None
    except UnicodeEncodeError as exc:
        return source.count("\n", 0, exc.start) + 1, source[exc.start]


def _with_code_lines(source: str, problems: list[tuple[int | None, str]]) -> list[tuple[int | None, str]]:
    lines = source.splitlines()
    out = []
    for line, msg in problems:
        if line and 0 < line <= len(lines) and "at statement" not in msg:
            msg = f"{msg} [code: {lines[line - 1].strip()[:120]}]"
        out.append((line, msg))
    return out


# ---------------------------------------------------------------------------------------------------------
# Signatures: which keyword arguments a skill's run() accepts


@dataclass(frozen=True)
class SkillSignature:
    """The keyword interface of `run(robot, ...)`.

    `params` maps each keyword parameter to the source text of its default, or None when it has none
    (a required argument). `accepts_any` is True when run() takes `**kwargs`.
    """

    params: dict[str, str | None] = field(default_factory=dict)
    accepts_any: bool = False
    robot_param: str | None = "robot"

    @property
    def required(self) -> list[str]:
        return [name for name, default in self.params.items() if default is None]

    def describe(self) -> str:
        parts = [name if d is None else f"{name}={d}" for name, d in self.params.items()]
        if self.accepts_any:
            parts.append("**kwargs")
        return ", ".join(parts) if parts else "no keyword arguments"


def skill_signature(source: str) -> SkillSignature:
    """Describe the run() the sandbox would call (the last `def run`); ValueError when the source does not
    parse or has no run()."""
    try:
        run = parse_code(source).run
    except CodeUnparsable as exc:
        raise ValueError(f"skill source does not parse: {exc.error}") from None
    if run is None:
        raise ValueError("skill source has no `def run(robot, **kwargs)`")
    return SkillSignature(params={p.name: p.default_source for p in run.params}, accepts_any=run.accepts_any,
                          robot_param=run.robot)


def accepted_kwargs(source: str) -> dict[str, str] | None:
    """Keyword arguments run() accepts, name -> default source text ("<required>" when it has none).

    None means run() takes `**kwargs` and accepts anything. Raises ValueError when the source has no run().
    """
    sig = skill_signature(source)
    if sig.accepts_any:
        return None
    return {name: ("<required>" if d is None else d) for name, d in sig.params.items()}


def check_call_kwargs(skill: str, sig: SkillSignature, given: Iterable[str]) -> str | None:
    """The problem with calling `skill` with these keyword names, or None when the call is fine."""
    given = list(given)
    if not sig.accepts_any:
        unknown = [k for k in given if k not in sig.params]
        if unknown:
            return (f"skill {skill!r} does not accept keyword argument(s) {', '.join(map(repr, unknown))}; "
                    f"it accepts: {sig.describe()}")
    missing = [k for k in sig.required if k not in given]
    if missing:
        return f"skill {skill!r} needs keyword argument(s) {', '.join(map(repr, missing))}; it accepts: {sig.describe()}"
    return None


# ---------------------------------------------------------------------------------------------------------
# The skill's name and its metadata (static validation is validation.py's, which imports this module)


def read_metadata(source: str) -> dict | None:
    """SKILL_METADATA as a dict when it is a literal, else None (never executes anything). The last assignment
    counts: it is what the module binds when it runs."""
    try:
        decl = parse_code(source).bound_metadata
    except CodeUnparsable:
        return None
    return dict(decl.mapping) if decl is not None and decl.mapping is not None else None


def skill_name_of(source: str, default: str = "skill") -> str:
    """The skill's SKILL_METADATA name when it is a valid skill name (`rvlab.skillcode.SKILL_NAME_RE`), else
    `default`."""
    meta = read_metadata(source)
    name = meta.get("name") if meta else None
    return name if valid_skill_name(name) else default
