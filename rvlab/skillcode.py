"""One model of a skill's code: what a skill module declares, read once with `ast`, and the one skill-name rule.

A skill is a Python module an LLM (or a person) wrote: a literal `SKILL_METADATA = {"name", "description",
"tags"}`, a `def run(robot, ...)` whose keyword parameters take defaults from the task, and `skills.call("name",
...)` calls of other skills. The sandbox (what run() accepts, which name a run goes by), the library (what a file
declares, which skills it calls), the store-time rename (agents.naming) and the lab's store dialog all need these
facts. They used to read them each with their own walk of the syntax tree and their own name pattern, and the
patterns disagreed; `parse_code` reads a source once into a frozen `SkillCode`, and `SKILL_NAME_RE` is the one
rule for a skill's name.

Nothing is ever imported or executed: skill code is untrusted, only the sandbox runs it. Values come from
`ast.literal_eval`, which evaluates literals only.

Where the consumers disagree about *which* statement counts when a module has more than one (two
`SKILL_METADATA` assignments, two `def run`), the model keeps every one (`SkillCode.metadata_decls`,
`SkillCode.runs`) and names the two readings: `metadata` (the first assignment: the one `set_metadata` rewrites
when a skill is renamed at store time) and `bound_metadata` / `run` (the last: what Python binds when the module
runs, so what the sandbox validates and calls). Keeping both is what keeps stored libraries and recorded runs
reading exactly as before.

Plain Python (`ast`, `re`, `dataclasses`), no rvlab imports: every layer may import it, the sandbox worker too.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass, field
from typing import Any

SKILL_NAME_RE = re.compile(r"^[a-z][a-z0-9_]{2,59}\Z")
"""A skill's name: lower case, starting with a letter, 3-60 characters of a-z, 0-9 and _.

It is a directory name in the library (`skills/<name>/v<N>.py`), a `skills.call` target written into code,
and a word in prompts, so it must be safe and stable in all three. This is the rule the store-time naming and
the lab's store dialog always applied, and every name a run can store passes it: the seed skills, the loop's
derived names and a person's edit in the store dialog. `\\Z`, not `$`: a trailing newline is no part of a name."""

SKILL_NAME_RULE = "3-60 characters, lower case letters, digits and _, starting with a letter"
"""`SKILL_NAME_RE` in words, for messages that say what is allowed."""

METADATA = "SKILL_METADATA"
RUN = "run"


def valid_skill_name(name: object) -> bool:
    """True when `name` is a string that `SKILL_NAME_RE` accepts (anything else is no skill name)."""
    return isinstance(name, str) and SKILL_NAME_RE.match(name) is not None


class CodeUnparsable(ValueError):
    """The source is not Python that `ast` can read.

    `error` is what `ast.parse` raised: a SyntaxError (with `lineno` and `msg`; null bytes too), a ValueError,
    or a RecursionError / MemoryError for absurdly nested code. Consumers word it each for their reader (the
    library's "syntax error at line N", the policy's "does not parse")."""

    def __init__(self, error: BaseException) -> None:
        self.error = error
        self.line: int | None = getattr(error, "lineno", None)
        super().__init__(str(error))


@dataclass(frozen=True)
class Span:
    """Lines `start` to `end` of the source, 1-based and inclusive (as `ast` counts them)."""

    start: int
    end: int


def _span(node: ast.stmt) -> Span:
    return Span(node.lineno, node.end_lineno or node.lineno)


_NOT_LITERAL: Any = object()


def _literal(node: ast.expr) -> Any:
    """The literal value of `node`, or `_NOT_LITERAL` when it is computed (a name, a call, an operation)."""
    try:
        return ast.literal_eval(node)
    except (ValueError, SyntaxError, TypeError, RecursionError, MemoryError):
        return _NOT_LITERAL


# ---- SKILL_METADATA -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MetadataDecl:
    """One top-level assignment to SKILL_METADATA.

    `literal` is its value when that is a literal (`is_literal`), else None; `mapping` is the literal when it
    is a dict. `annotated`: `SKILL_METADATA: dict = {...}`. `chained`: it has other targets as well
    (`A = SKILL_METADATA = {...}`). The library and the policy read these two forms differently (see
    `library.skillfile`), so the model records them instead of deciding."""

    span: Span
    is_literal: bool
    literal: Any
    annotated: bool = False
    chained: bool = False
    node: ast.stmt | None = field(default=None, repr=False, compare=False)  # in `SkillCode.tree`: read only

    @property
    def mapping(self) -> dict[str, Any] | None:
        return self.literal if isinstance(self.literal, dict) else None

    @property
    def name(self) -> str | None:
        """The name when it is a string (valid or not: `valid_skill_name` says), else None."""
        value = (self.mapping or {}).get("name")
        return value if isinstance(value, str) else None

    @property
    def description(self) -> str | None:
        value = (self.mapping or {}).get("description")
        return value if isinstance(value, str) else None

    @property
    def tags(self) -> tuple[str, ...] | None:
        """The tags when they are a list (or tuple) of strings, else None."""
        value = (self.mapping or {}).get("tags")
        if isinstance(value, (list, tuple)) and all(isinstance(t, str) for t in value):
            return tuple(value)
        return None


def _metadata_decl(node: ast.stmt) -> MetadataDecl | None:
    if isinstance(node, ast.Assign):
        names = [t for t in node.targets if isinstance(t, ast.Name) and t.id == METADATA]
        if not names:
            return None
        value, annotated, chained = node.value, False, len(node.targets) > 1
    elif isinstance(node, ast.AnnAssign) and node.value is not None:
        if not (isinstance(node.target, ast.Name) and node.target.id == METADATA):
            return None
        value, annotated, chained = node.value, True, False
    else:
        return None
    literal = _literal(value)
    is_literal = literal is not _NOT_LITERAL
    return MetadataDecl(_span(node), is_literal, literal if is_literal else None, annotated, chained, node)


# ---- run() ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Param:
    """One parameter of run(). `default_source` is the default's source text, None when it has none;
    `literal` its value when the default is a literal (`is_literal`; `math.pi` is not)."""

    name: str
    default_source: str | None = None
    is_literal: bool = False
    literal: Any = None
    default_node: ast.expr | None = field(default=None, repr=False, compare=False)  # its place in the source; read only

    @property
    def required(self) -> bool:
        return self.default_source is None


def _param(arg: ast.arg, default: ast.expr | None) -> Param:
    if default is None:
        return Param(arg.arg)
    literal = _literal(default)
    if literal is _NOT_LITERAL:
        return Param(arg.arg, ast.unparse(default), default_node=default)
    return Param(arg.arg, ast.unparse(default), True, literal, default)


@dataclass(frozen=True)
class RunDef:
    """One top-level `def run(...)` (or `async def run`, which the policy refuses): its signature and lines.

    `positional` includes the first parameter, the robot; `params` are the keyword parameters after it (the
    positional ones, then the keyword-only ones), in order."""

    span: Span
    is_async: bool
    positional: tuple[Param, ...]
    keyword_only: tuple[Param, ...]
    positional_only: int = 0  # how many of `positional` come before a `/`
    vararg: str | None = None  # `*args`
    kwarg: str | None = None  # `**kwargs`
    returns_value: bool = False  # a `return <value>` anywhere in it (nested functions included)
    node: ast.FunctionDef | ast.AsyncFunctionDef | None = field(default=None, repr=False, compare=False)  # read only

    @property
    def robot(self) -> str | None:
        """The first parameter's name (skills call it `robot`), None when run() takes none."""
        return self.positional[0].name if self.positional else None

    @property
    def params(self) -> tuple[Param, ...]:
        return self.positional[1:] + self.keyword_only

    @property
    def keywords(self) -> tuple[str, ...]:
        """The keyword parameters' names (after the robot)."""
        return tuple(p.name for p in self.params)

    @property
    def accepts_any(self) -> bool:
        """run() takes `**kwargs`: any keyword is accepted."""
        return self.kwarg is not None


def _run_def(node: ast.FunctionDef | ast.AsyncFunctionDef) -> RunDef:
    args = node.args
    positional = list(args.posonlyargs) + list(args.args)
    # defaults align with the tail of the positional parameters
    pad: list[ast.expr | None] = [None] * (len(positional) - len(args.defaults))
    defaults = pad + list(args.defaults)
    return RunDef(
        span=_span(node),
        is_async=isinstance(node, ast.AsyncFunctionDef),
        positional=tuple(_param(a, d) for a, d in zip(positional, defaults)),
        keyword_only=tuple(_param(a, d) for a, d in zip(args.kwonlyargs, args.kw_defaults)),
        positional_only=len(args.posonlyargs),
        vararg=args.vararg.arg if args.vararg else None,
        kwarg=args.kwarg.arg if args.kwarg else None,
        returns_value=any(isinstance(n, ast.Return) and n.value is not None for n in ast.walk(node)),
        node=node,
    )


# ---- skills.call ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SkillCall:
    """One `skills.call("name", ...)` with a string literal for the name, anywhere in the module.

    `target` is the name as written (`"stack@2"` pins a version); `skill` is the skill's name without the pin.
    `keywords` are the keyword argument names (None for `**mapping`); `positional` counts every positional
    argument, the name included."""

    target: str
    line: int
    keywords: tuple[str | None, ...] = ()
    positional: int = 1

    @property
    def skill(self) -> str:
        return self.target.split("@", 1)[0]


def _skill_call(node: ast.AST) -> SkillCall | None:
    if not isinstance(node, ast.Call) or not node.args:
        return None
    func, first = node.func, node.args[0]
    if (isinstance(func, ast.Attribute) and func.attr == "call" and isinstance(func.value, ast.Name)
            and func.value.id == "skills" and isinstance(first, ast.Constant) and isinstance(first.value, str)):
        return SkillCall(first.value, node.lineno, tuple(k.arg for k in node.keywords), len(node.args))
    return None


# ---- the model ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SkillCode:
    """What a skill's source declares. Build it with `parse_code`.

    `metadata_decls` and `runs` are every top-level SKILL_METADATA assignment and `def run`, in source order;
    `calls` every literal `skills.call`, in `ast.walk` order (breadth first: the order the library has always
    listed a skill's callees in). `tree` is the parsed module, for a consumer's own checks (the policy's walk
    over robot calls), and each declaration's `node` is its statement in it; read them, never change them."""

    source: str
    metadata_decls: tuple[MetadataDecl, ...]
    runs: tuple[RunDef, ...]
    calls: tuple[SkillCall, ...]
    tree: ast.Module = field(repr=False, compare=False)

    @property
    def metadata(self) -> MetadataDecl | None:
        """The first `SKILL_METADATA = ...` (annotated ones aside): the one `set_metadata` rewrites, so the one
        the store-time naming and the planner read."""
        return next((d for d in self.metadata_decls if not d.annotated), None)

    @property
    def bound_metadata(self) -> MetadataDecl | None:
        """The last `SKILL_METADATA = ...` (annotated ones aside): what the module binds when it runs, so what
        the sandbox policy validates."""
        return next((d for d in reversed(self.metadata_decls) if not d.annotated), None)

    @property
    def run(self) -> RunDef | None:
        """The last plain `def run`: the function the sandbox calls (a later definition replaces an earlier one
        when the module runs)."""
        return next((r for r in reversed(self.runs) if not r.is_async), None)

    @property
    def name(self) -> str | None:
        """`metadata`'s name when it is a string."""
        return self.metadata.name if self.metadata else None

    @property
    def description(self) -> str | None:
        return self.metadata.description if self.metadata else None

    @property
    def tags(self) -> tuple[str, ...] | None:
        return self.metadata.tags if self.metadata else None

    @property
    def metadata_span(self) -> Span | None:
        return self.metadata.span if self.metadata else None

    @property
    def run_span(self) -> Span | None:
        return self.run.span if self.run else None

    @property
    def called(self) -> tuple[str, ...]:
        """The skills it calls, each once, version pins dropped, in first-seen order."""
        return tuple(dict.fromkeys(c.skill for c in self.calls))


def parse_code(source: str) -> SkillCode:
    """Read `source` into a SkillCode; CodeUnparsable when `ast` cannot parse it. Never runs anything."""
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        raise CodeUnparsable(exc) from None
    decls = tuple(d for d in map(_metadata_decl, tree.body) if d is not None)
    runs = tuple(_run_def(n) for n in tree.body
                 if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.name == RUN)
    calls = tuple(c for c in map(_skill_call, ast.walk(tree)) if c is not None)
    return SkillCode(source, decls, runs, calls, tree)


def code_of(source: "str | SkillCode") -> SkillCode:
    """`source`'s model: itself when it is one already, else `parse_code(source)`. Every consumer of a skill's
    code takes either, so one attempt parses its code once and hands the model on (the planner's mends, the
    metadata completion, the skill validation, the sandbox's source check), re-parsing only a rewritten source."""
    return source if isinstance(source, SkillCode) else parse_code(source)


# ---- the store-time rewrite -----------------------------------------------------------------------------------


def set_metadata(source: "str | SkillCode", name: str | None = None, description: str | None = None,
                 tags: list[str] | None = None) -> str:
    """`source` with its SKILL_METADATA literal (`SkillCode.metadata`) rewritten; every other line unchanged.

    The loop renames a verified skill at store time (agents.naming decides the name), a person may edit it in
    the store dialog, and `skills doctor` replays the same rewrite to recognise an intact copy of a stored
    version in the run that produced it (library.restore). It lives below the library so that both sides
    use one rewrite: a byte of difference and the doctor would not find the copy.

    Unchanged when nothing is given or there is no SKILL_METADATA; CodeUnparsable for code that does not
    parse and ValueError for a SKILL_METADATA that is not a literal dict."""
    if not (name or description or tags):
        return source.source if isinstance(source, SkillCode) else source
    code = code_of(source)
    source = code.source
    decl = code.metadata
    if decl is None:
        return source
    if decl.mapping is None:
        raise ValueError("SKILL_METADATA is not a literal dict; it cannot be rewritten")
    meta = dict(decl.mapping)
    if name:
        meta["name"] = name
    if description:
        meta["description"] = description
    if tags:
        meta["tags"] = list(tags)
    lines = source.splitlines(keepends=True)
    body = "SKILL_METADATA = {\n" + "".join(f"    {k!r}: {v!r},\n" for k, v in meta.items()) + "}\n"
    return "".join(lines[:decl.span.start - 1]) + body + "".join(lines[decl.span.end:])
