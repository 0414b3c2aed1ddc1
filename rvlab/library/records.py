"""The library's data: a skill version's sidecar record, its provenance, verification and search hits.

Sidecars are plain JSON next to the code so a library stays readable without rvlab. Unknown keys are kept
in `extra` on the way in and written back out, so a newer rvlab's fields survive an older one's rewrite.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from typing import Any

from rvlab.library.errors import SidecarError
from rvlab.library.skillfile import KwargSpec, ParsedSkill

SIDECAR_FORMAT = 1
SOURCES = ("seed", "learned", "imported", "recovered")
"""Where a version came from. `recovered`: its sidecar was lost and `doctor` rebuilt it from the code."""


def _split_known(cls: type, data: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    names = {f.name for f in fields(cls)} - {"extra"}
    known = {k: v for k, v in data.items() if k in names}
    extra = {k: v for k, v in data.items() if k not in names}
    return known, extra


class _FlatExtra:
    """Sidecar records keep unknown keys in `extra` and write them back flat beside the known fields, so a
    sidecar written by a newer rvlab round-trips through an older one."""

    extra: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        data = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "extra"}  # type: ignore[arg-type]
        data.update(self.extra)
        return data


@dataclass
class Provenance(_FlatExtra):
    """How a version came to be: enough to reproduce or distrust it later."""

    source: str = "learned"
    task: str | None = None
    verdict: str | None = None  # the critic's verdict ("success", "failure", ...)
    confidence: float | None = None
    checks: list[dict[str, Any]] = field(default_factory=list)  # programmatic check results
    scene: str | None = None
    seed: int | None = None
    model: str | None = None
    backend: str | None = None
    timestamp: float = field(default_factory=time.time)
    sha256: str = ""  # of the code this provenance describes
    extra: dict[str, Any] = field(default_factory=dict)


    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> "Provenance":
        if data is None:
            return cls()
        if not isinstance(data, dict):
            raise SidecarError(f"provenance must be an object, got {type(data).__name__}")
        known, extra = _split_known(cls, data)
        nested = data.get("extra")
        if isinstance(nested, dict):  # callers may pass {"extra": {...}}: keep those keys flat, not nested
            extra.pop("extra", None)
            extra = {**nested, **extra}
        prov = cls(**known, extra=extra)
        if not isinstance(prov.checks, list):
            prov.checks = [prov.checks]
        return prov


@dataclass
class Verification(_FlatExtra):
    """The latest sandbox run of a version on a fresh scene (`rvlab skills verify`, `skills add`)."""

    time: float
    ok: bool
    scene: str | None = None
    seed: int | None = None
    ended: str | None = None  # the sandbox's ending: returned, raised, wall_timeout, ...
    error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> "Verification | None":
        if data is None:
            return None
        if not isinstance(data, dict) or "ok" not in data:
            raise SidecarError("last_verified must be null or an object with `time` and `ok`")
        known, extra = _split_known(cls, data)
        known.setdefault("time", 0.0)
        known["ok"] = bool(known["ok"])
        return cls(**known, extra=extra)


@dataclass
class SkillRecord:
    """One stored version of a skill (the sidecar `v<N>.json`), plus where its code lives.

    `status` is derived: `verified` (last sandbox run passed), `failed` (it failed: a regression to look
    at), `unverified` (never run in this library, e.g. seeds before `skills verify`, `add --no-verify`).
    """

    name: str
    version: int
    description: str
    tags: list[str] = field(default_factory=list)
    kwargs: list[KwargSpec] = field(default_factory=list)
    accepts_any_kwargs: bool = False
    calls: list[str] = field(default_factory=list)
    provenance: Provenance = field(default_factory=Provenance)
    uses: int = 0
    successes: int = 0
    last_verified: Verification | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def ref(self) -> str:
        return f"{self.name}@{self.version}"

    @property
    def sha256(self) -> str:
        return self.provenance.sha256

    @property
    def status(self) -> str:
        if self.last_verified is None:
            return "unverified"
        return "verified" if self.last_verified.ok else "failed"

    def kwarg_defaults(self) -> dict[str, Any]:
        return {k.name: k.default for k in self.kwargs if not k.required and k.default_source is None}

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "format": SIDECAR_FORMAT,
            "name": self.name,
            "version": self.version,
            "description": self.description,
            "tags": list(self.tags),
            "kwargs": [k.to_dict() for k in self.kwargs],
            "accepts_any_kwargs": self.accepts_any_kwargs,
            "calls": list(self.calls),
            "provenance": self.provenance.to_dict(),
            "uses": self.uses,
            "successes": self.successes,
            "last_verified": self.last_verified.to_dict() if self.last_verified else None,
        }
        for key, value in self.extra.items():
            data.setdefault(key, value)
        return data

    @classmethod
    def from_dict(cls, data: Any) -> "SkillRecord":
        """Validate a sidecar; raises SidecarError naming the first bad field."""
        if not isinstance(data, dict):
            raise SidecarError(f"expected a JSON object, got {type(data).__name__}")
        for key, typ in (("name", str), ("version", int), ("description", str)):
            if not isinstance(data.get(key), typ) or isinstance(data.get(key), bool):
                raise SidecarError(f"field {key!r} missing or not a {typ.__name__}")
        try:
            kwargs = [KwargSpec.from_dict(k) for k in data.get("kwargs", [])]
        except (KeyError, TypeError, AttributeError):
            raise SidecarError("field 'kwargs' must be a list of {name, required, default}") from None
        tags = data.get("tags", [])
        calls = data.get("calls", [])
        if not isinstance(tags, list) or not isinstance(calls, list):
            raise SidecarError("fields 'tags' and 'calls' must be lists")
        try:
            uses, successes = int(data.get("uses", 0)), int(data.get("successes", 0))
        except (TypeError, ValueError):
            raise SidecarError("fields 'uses' and 'successes' must be integers") from None
        try:
            provenance = Provenance.from_dict(data.get("provenance"))
            verified = Verification.from_dict(data.get("last_verified"))
        except TypeError as exc:
            raise SidecarError(f"bad provenance or last_verified: {exc}") from None
        known = {"format", "name", "version", "description", "tags", "kwargs", "accepts_any_kwargs", "calls",
                 "provenance", "uses", "successes", "last_verified"}
        return cls(
            name=data["name"],
            version=data["version"],
            description=data["description"],
            tags=[str(t) for t in tags],
            kwargs=kwargs,
            accepts_any_kwargs=bool(data.get("accepts_any_kwargs", False)),
            calls=[str(c) for c in calls],
            provenance=provenance,
            uses=uses,
            successes=successes,
            last_verified=verified,
            extra={k: v for k, v in data.items() if k not in known},
        )

    @classmethod
    def from_parsed(cls, parsed: ParsedSkill, version: int, provenance: Provenance) -> "SkillRecord":
        provenance.sha256 = parsed.sha256
        return cls(
            name=parsed.name,
            version=version,
            description=parsed.description,
            tags=list(parsed.tags),
            kwargs=list(parsed.kwargs),
            accepts_any_kwargs=parsed.accepts_any_kwargs,
            calls=list(parsed.calls),
            provenance=provenance,
        )

    def refresh_from(self, parsed: ParsedSkill) -> bool:
        """Bring the fields derived from the code up to date; True if anything changed."""
        before = (self.description, self.tags, self.kwargs, self.accepts_any_kwargs, self.calls, self.sha256)
        self.description = parsed.description
        self.tags = list(parsed.tags)
        self.kwargs = list(parsed.kwargs)
        self.accepts_any_kwargs = parsed.accepts_any_kwargs
        self.calls = list(parsed.calls)
        self.provenance.sha256 = parsed.sha256
        return before != (self.description, self.tags, self.kwargs, self.accepts_any_kwargs, self.calls,
                          self.sha256)


@dataclass(frozen=True)
class SearchHit:
    """One retrieval result, best first; `score` is cosine similarity (higher is closer)."""

    name: str
    version: int
    score: float
    description: str
    tags: list[str]

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "version": self.version, "score": round(float(self.score), 6),
                "description": self.description, "tags": list(self.tags)}
