"""The library's trash: what `rvlab skills rm` removed, listed and put back with `rvlab skills restore`.

`SkillLibrary.remove` moves a version's code and sidecar to `<library>/trash/<batch>/skills/<name>/` (one
batch per removal, named by a sortable stamp); nothing here deletes anything. Restoring moves the files back
under the same version numbers and re-indexes the name, so a restored skill is exactly the one removed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from rvlab.library import dirlayout
from rvlab.library.errors import LibraryError
from rvlab.library.records import SkillRecord
from rvlab.library.store import SkillLibrary, parse_ref


class NotInTrash(LibraryError):
    """Nothing by that name (or version) is in the trash."""


@dataclass(frozen=True)
class TrashEntry:
    """One removed skill in one removal batch."""

    batch: str  # the removal's stamp (sortable: the newest is last)
    name: str
    versions: tuple[int, ...]
    path: Path  # <library>/trash/<batch>/skills/<name>

    def to_dict(self) -> dict[str, object]:
        return {"batch": self.batch, "name": self.name, "versions": list(self.versions), "path": str(self.path)}


def list_trash(library: SkillLibrary) -> list[TrashEntry]:
    """Every removed skill, oldest removal first."""
    trash = library.root / dirlayout.TRASH_DIR
    entries = []
    for batch in sorted(p for p in trash.iterdir() if p.is_dir()) if trash.is_dir() else []:
        skills = batch / dirlayout.SKILLS_DIR
        for directory in sorted(p for p in skills.iterdir() if p.is_dir()) if skills.is_dir() else []:
            versions = sorted({int(m.group(1)) for f in directory.iterdir()
                               if (m := dirlayout.VERSION_FILE_RE.match(f.name)) and m.group(2) == "py"})
            if versions:
                entries.append(TrashEntry(batch.name, directory.name, tuple(versions), directory))
    return entries


def restore(library: SkillLibrary, ref: str) -> list[SkillRecord]:
    """Put back the most recent removal of NAME (or of NAME@V); returns the restored versions.

    Refuses (LibraryError) when a restored version number is taken again in the library: the files stay in the
    trash and the message says which version is in the way."""
    name, pinned = parse_ref(ref)
    candidates = [e for e in list_trash(library) if e.name == name and (pinned is None or pinned in e.versions)]
    if not candidates:
        held = sorted({e.name for e in list_trash(library)})
        raise NotInTrash(f"no removed skill {ref!r} in {library.root / dirlayout.TRASH_DIR}"
                         + (f"; the trash holds: {', '.join(held)}" if held else "; the trash is empty"))
    entry = candidates[-1]
    versions = [pinned] if pinned is not None else list(entry.versions)
    with library.write_lock():
        taken = [v for v in versions if v in library.versions(name)]
        if taken:
            raise LibraryError(f"{name}@{taken[0]} exists in the library again; remove it first "
                               f"(`rvlab skills rm {name}@{taken[0]}`) to restore the removed one")
        target = library.skills_dir / name
        target.mkdir(parents=True, exist_ok=True)
        for version in versions:
            for kind in ("json", "py"):  # the code last: a version appears complete or not at all
                source = entry.path / f"v{version}.{kind}"
                if source.exists():
                    os.replace(source, target / source.name)
        _prune(entry.path, library.root / dirlayout.TRASH_DIR)
    library.sync_index([name])
    return [library.load(name, v) for v in versions]


def _prune(directory: Path, stop: Path) -> None:
    """Remove the now-empty folders of a restored batch (never anything with files in it)."""
    while directory != stop and directory.is_dir() and not any(directory.iterdir()):
        directory.rmdir()
        directory = directory.parent
