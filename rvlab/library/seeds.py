"""Seeding: a new library starts with copies of the repository's `skills/*.py`.

Copies, not references, so the library directory is self-contained: moved to another machine (or used
after the checkout changes) it still holds the exact code it was created with. Seeds are recorded as
never verified in this library until `rvlab skills verify` runs them; the repository's tests verify them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

from rvlab.library.errors import LibraryError
from rvlab.library.records import Provenance, SkillRecord


class AddsSkills(Protocol):
    """What seeding uses of a `SkillLibrary` (rvlab.library.store, which imports this module: not imported here)."""

    problems: list[str]

    def add(self, source: str, provenance: Provenance, **kwargs: Any) -> SkillRecord: ...


def seed_files(seed_dir: Path) -> list[Path]:
    if not seed_dir.is_dir():
        return []
    return sorted(p for p in seed_dir.glob("*.py") if not p.name.startswith("_"))


def seed_library(library: AddsSkills, seed_dir: Path) -> list[SkillRecord]:
    """Add every seed skill (files only; the index builds itself when first opened)."""
    added = []
    for path in seed_files(seed_dir):
        try:
            source = path.read_text(encoding="utf-8")
            record = library.add(
                source,
                Provenance(source="seed", task=f"seed skill {path.name}", extra={"seed_file": path.name}),
                verified=None,
                index=False,
                where=str(path),
            )
        except (OSError, UnicodeDecodeError, LibraryError) as exc:
            library.problems.append(f"seed {path} skipped: {exc}")
            continue
        added.append(record)
    return added
