"""Reads a skill module's declarations with `ast`, never by importing or executing it.

Skill code is untrusted (an LLM wrote it); only the sandbox may run it. Everything the library needs to
know, the metadata, the keyword arguments `run` accepts with their defaults and the other skills it calls
through `skills.call("name", ...)`, is recovered from the syntax tree.
"""

from __future__ import annotations

import ast
import hashlib
import re
from dataclasses import dataclass, field
from typing import Any

from rvlab.library.errors import InvalidSkill

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
"""Skill names double as directory names and `skills.call` targets: identifiers, at most 64 characters."""

_NO_DEFAULT = object()


@dataclass(frozen=True)
class KwargSpec:
    """One keyword argument of `run`: its default when it is a literal, else the default's source text."""

    name: str
    required: bool = False
    default: Any = None
    default_source: str | None = None  # set when the default is an expression (e.g. `math.pi`)

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"name": self.name, "required": self.required}
        if not self.required:
            if self.default_source is not None:
                data["default_source"] = self.default_source
            else:
                data["default"] = self.default
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "KwargSpec":
        return cls(
            name=str(data["name"]),
            required=bool(data.get("required", False)),
            default=data.get("default"),
            default_source=data.get("default_source"),
        )


@dataclass(frozen=True)
class ParsedSkill:
    """What a skill file declares. `sha256` is of the exact bytes, so edits are detectable."""

    name: str
    description: str
    tags: tuple[str, ...]
    kwargs: tuple[KwargSpec, ...]
    accepts_any_kwargs: bool
    calls: tuple[str, ...]
    sha256: str
    metadata: dict[str, Any] = field(default_factory=dict)


def sha256_text(source: str) -> str:
    return hashlib.sha256(source.encode("utf-8")).hexdigest()


def valid_name(name: str) -> bool:
    return bool(NAME_RE.match(name))


def _jsonable(value: Any) -> Any:
    """Literal defaults as JSON: tuples become lists, sets sorted lists, bytes and complex their repr."""
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted((_jsonable(v) for v in value), key=repr)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (bytes, complex)):
        return repr(value)
    return value


def _find_metadata(tree: ast.Module, where: str) -> dict[str, Any]:
    for node in tree.body:
        target: ast.expr | None = None
        value: ast.expr | None = None
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target, value = node.targets[0], node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            target, value = node.target, node.value
        if isinstance(target, ast.Name) and target.id == "SKILL_METADATA":
            try:
                meta = ast.literal_eval(value)
            except (ValueError, SyntaxError, TypeError):
                raise InvalidSkill(
                    f"{where}: SKILL_METADATA must be a literal dict (strings, lists, numbers), "
                    f"not computed at line {node.lineno}"
                ) from None
            if not isinstance(meta, dict):
                raise InvalidSkill(f"{where}: SKILL_METADATA must be a dict, got {type(meta).__name__}")
            return meta
    raise InvalidSkill(
        f"{where}: no SKILL_METADATA at module level; a skill declares "
        'SKILL_METADATA = {"name": ..., "description": ..., "tags": [...]}'
    )


def _find_run(tree: ast.Module, where: str) -> ast.FunctionDef:
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == "run":
            return node
        if isinstance(node, ast.AsyncFunctionDef) and node.name == "run":
            raise InvalidSkill(f"{where}: run must be a plain function, not async (line {node.lineno})")
    raise InvalidSkill(f"{where}: no module-level `def run(robot, **kwargs)`")


def _kwargs_of(run: ast.FunctionDef, where: str) -> tuple[tuple[KwargSpec, ...], bool]:
    args = run.args
    positional = list(args.posonlyargs) + list(args.args)
    if not positional:
        raise InvalidSkill(f"{where}: run must take the robot as its first argument: def run(robot, ...)")
    defaults: list[Any] = [_NO_DEFAULT] * (len(positional) - len(args.defaults)) + list(args.defaults)
    pairs = list(zip(positional, defaults))[1:]  # skip `robot`
    pairs += list(zip(args.kwonlyargs, args.kw_defaults))
    specs: list[KwargSpec] = []
    for arg, default in pairs:
        if default is _NO_DEFAULT or default is None:
            specs.append(KwargSpec(name=arg.arg, required=True))
            continue
        try:
            specs.append(KwargSpec(name=arg.arg, default=_jsonable(ast.literal_eval(default))))
        except (ValueError, SyntaxError, TypeError):
            specs.append(KwargSpec(name=arg.arg, default_source=ast.unparse(default)))
    return tuple(specs), args.kwarg is not None


def _calls_of(tree: ast.Module) -> tuple[str, ...]:
    """Names passed as a string literal to `skills.call(...)` anywhere in the module, in first-seen order."""
    seen: dict[str, None] = {}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or not node.args:
            continue
        func = node.func
        if (
            isinstance(func, ast.Attribute)
            and func.attr == "call"
            and isinstance(func.value, ast.Name)
            and func.value.id == "skills"
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            seen.setdefault(node.args[0].value.split("@", 1)[0], None)
    return tuple(seen)


def parse_skill(source: str, where: str = "skill") -> ParsedSkill:
    """Parse and check a skill module's declarations; raises InvalidSkill with a fix-it message."""
    try:
        tree = ast.parse(source, filename=where)
    except SyntaxError as exc:
        if exc.lineno is None:  # e.g. null bytes: not a position problem
            raise InvalidSkill(f"{where}: cannot parse: {exc.msg}") from None
        raise InvalidSkill(f"{where}: syntax error at line {exc.lineno}: {exc.msg}") from None
    except ValueError as exc:
        raise InvalidSkill(f"{where}: cannot parse: {exc}") from None
    meta = _find_metadata(tree, where)
    name = meta.get("name")
    if not isinstance(name, str) or not valid_name(name):
        raise InvalidSkill(
            f"{where}: SKILL_METADATA['name'] must be an identifier (letters, digits, underscore; "
            f"at most 64 characters), got {name!r}"
        )
    description = meta.get("description")
    if not isinstance(description, str) or not description.strip():
        raise InvalidSkill(
            f"{where}: SKILL_METADATA['description'] must be a non-empty string: it is what retrieval searches"
        )
    tags = meta.get("tags", [])
    if isinstance(tags, str):
        tags = [tags]
    if not isinstance(tags, (list, tuple)) or not all(isinstance(t, str) for t in tags):
        raise InvalidSkill(f"{where}: SKILL_METADATA['tags'] must be a list of strings, got {tags!r}")
    run = _find_run(tree, where)
    kwargs, accepts_any = _kwargs_of(run, where)
    return ParsedSkill(
        name=name,
        description=" ".join(description.split()),
        tags=tuple(dict.fromkeys(t.strip() for t in tags if t.strip())),
        kwargs=kwargs,
        accepts_any_kwargs=accepts_any,
        calls=_calls_of(tree),
        sha256=sha256_text(source),
        metadata=_jsonable(meta),
    )
