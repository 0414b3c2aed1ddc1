"""Reads a skill module's declarations with `ast`, never by importing or executing it.

Skill code is untrusted (an LLM wrote it); only the sandbox may run it. Everything the library needs to
know, the metadata, the keyword arguments `run` accepts with their defaults and the other skills it calls
through `skills.call("name", ...)`, is recovered from the syntax tree by `rvlab.skillcode` (the one model of a
skill's code, shared with the sandbox and the agents); this module adds the library's own checks and words
them for `InvalidSkill`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

from rvlab.library.errors import InvalidSkill
from rvlab.skillcode import (SKILL_NAME_RULE, CodeUnparsable, MetadataDecl, Param, RunDef, SkillCode, parse_code,
                             valid_skill_name)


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


valid_name = valid_skill_name
"""The one skill-name rule (`rvlab.skillcode.SKILL_NAME_RE`): names are directory names and `skills.call`
targets. Kept under this name for the library modules that import it from here."""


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


def _library_metadata(code: SkillCode, where: str) -> dict[str, Any]:
    """The first `SKILL_METADATA = {...}` or `SKILL_METADATA: dict = {...}` (an assignment with other targets as
    well does not count): the library's reading since its first format, kept so stored files read as before."""
    decl: MetadataDecl | None = next((d for d in code.metadata_decls if d.annotated or not d.chained), None)
    if decl is None:
        raise InvalidSkill(
            f"{where}: no SKILL_METADATA at module level; a skill declares "
            'SKILL_METADATA = {"name": ..., "description": ..., "tags": [...]}'
        )
    if not decl.is_literal:
        raise InvalidSkill(
            f"{where}: SKILL_METADATA must be a literal dict (strings, lists, numbers), "
            f"not computed at line {decl.span.start}"
        )
    if decl.mapping is None:
        raise InvalidSkill(f"{where}: SKILL_METADATA must be a dict, got {type(decl.literal).__name__}")
    return decl.mapping


def _library_run(code: SkillCode, where: str) -> RunDef:
    """The first top-level `def run`; an `async def run` before it is refused (the sandbox could not call it)."""
    if not code.runs:
        raise InvalidSkill(f"{where}: no module-level `def run(robot, **kwargs)`")
    run = code.runs[0]
    if run.is_async:
        raise InvalidSkill(f"{where}: run must be a plain function, not async (line {run.span.start})")
    if not run.positional:
        raise InvalidSkill(f"{where}: run must take the robot as its first argument: def run(robot, ...)")
    return run


def _kwarg_spec(param: Param) -> KwargSpec:
    if param.required:
        return KwargSpec(name=param.name, required=True)
    if param.is_literal:
        return KwargSpec(name=param.name, default=_jsonable(param.literal))
    return KwargSpec(name=param.name, default_source=param.default_source)


def parse_skill(source: str, where: str = "skill") -> ParsedSkill:
    """Parse and check a skill module's declarations; raises InvalidSkill with a fix-it message."""
    try:
        code = parse_code(source)
    except CodeUnparsable as exc:
        error = exc.error
        if isinstance(error, SyntaxError) and error.lineno is not None:
            raise InvalidSkill(f"{where}: syntax error at line {error.lineno}: {error.msg}") from None
        if isinstance(error, SyntaxError):  # no position to point at
            raise InvalidSkill(f"{where}: cannot parse: {error.msg}") from None
        raise InvalidSkill(f"{where}: cannot parse: {error}") from None
    meta = _library_metadata(code, where)
    name = meta.get("name")
    if not valid_name(name):
        raise InvalidSkill(f"{where}: SKILL_METADATA['name'] must be an identifier of {SKILL_NAME_RULE}, got {name!r}")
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
    run = _library_run(code, where)
    return ParsedSkill(
        name=name,
        description=" ".join(description.split()),
        tags=tuple(dict.fromkeys(t.strip() for t in tags if t.strip())),
        kwargs=tuple(_kwarg_spec(p) for p in run.params),
        accepts_any_kwargs=run.accepts_any,
        calls=code.called,
        sha256=sha256_text(source),
        metadata=_jsonable(meta),
    )
