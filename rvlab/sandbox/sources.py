"""Where `skills.call` finds stored skills: the library as seen from the sandbox.

A `SkillSource` only has to name skills and return their source text; the sandbox compiles and runs that
text under its own policy (stored skills are never imported directly). The sandbox never opens the library
itself (it is below the library): whoever builds a runner hands it one, e.g. the loop's session its
`SkillLibrary` (which is a SkillSource) and `rvlab exec` the library before the seeds
(`rvlab.library.commands.exec_skill_source`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from rvlab.skillcode import valid_skill_name


@runtime_checkable
class SkillSource(Protocol):
    def names(self) -> list[str]: ...

    def source(self, name: str) -> str | None: ...


class EmptySkillSource:
    def names(self) -> list[str]:
        return []

    def source(self, name: str) -> str | None:
        return None


class MappingSkillSource:
    """Skills held in memory: name -> source (tests, the lab's unsaved edits)."""

    def __init__(self, skills: Mapping[str, str] | None = None):
        self.skills = dict(skills or {})

    def names(self) -> list[str]:
        return sorted(self.skills)

    def source(self, name: str) -> str | None:
        return self.skills.get(name)


class DirectorySkillSource:
    """`<dir>/<name>.py` files, e.g. the repository's seed skills in `skills/`."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)

    def names(self) -> list[str]:
        if not self.directory.is_dir():
            return []
        return sorted(p.stem for p in self.directory.glob("*.py") if valid_skill_name(p.stem))

    def source(self, name: str) -> str | None:
        if not valid_skill_name(name):  # also what keeps a name from naming a path outside the directory
            return None
        path = self.directory / f"{name}.py"
        try:
            return path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            return None


class ChainSkillSource:
    """The first source that knows a name wins (e.g. the library, then the seed skills)."""

    def __init__(self, sources: Iterable[SkillSource]):
        self.sources = list(sources)

    def names(self) -> list[str]:
        seen: dict[str, None] = {}
        for src in self.sources:
            for name in src.names():
                seen.setdefault(name, None)
        return sorted(seen)

    def source(self, name: str) -> str | None:
        for src in self.sources:
            text = src.source(name)
            if text is not None:
                return text
        return None


class LibrarySkillSource:
    """Adapter over `rvlab.library.store.SkillLibrary`: latest version of each stored skill."""

    def __init__(self, library: Any):
        self.library = library

    def names(self) -> list[str]:
        try:
            records = self.library.list()
        except Exception:  # noqa: BLE001 - a broken library must not break execution
            return []
        names = []
        for rec in records:
            name = rec if isinstance(rec, str) else getattr(rec, "name", None)
            if isinstance(name, str):
                names.append(name)
        return sorted(set(names))

    def source(self, name: str) -> str | None:
        try:
            record = self.library.get(name)
        except Exception:  # noqa: BLE001 - unknown skill or unreadable record
            return None
        if record is None:
            return None
        if isinstance(record, str):
            return record
        for attr in ("source", "code"):
            text = getattr(record, attr, None)
            if isinstance(text, str):
                return text
        return None


def seed_skills_dir() -> Path:
    """The repository's seed skills (`skills/`), the one place that names them (`rvlab.library.store.
    default_seed_dir` returns this): found from `rvlab.config.REPO_ROOT` here, since the sandbox must not
    import the library."""
    from rvlab.config import REPO_ROOT  # here: importing the sandbox stays light

    return REPO_ROOT / "skills"
