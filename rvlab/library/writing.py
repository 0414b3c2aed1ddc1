"""The versioned write path: new versions, sidecar updates and removals, serialised and crash-safe.

Why a module of its own: every change to a library directory goes through here, under one lock
(`write_lock`: an RLock for threads, flock on `<library>/.write-lock` for processes), written atomically
(`atomic`), never overwriting: a new version takes the next free number (`atomic_create_bytes` fails if
another writer took it), a damaged sidecar in the way is moved to `<library>/quarantine/`, and removed
versions go to `<library>/trash/` (`dirlayout.move_aside`). Writers that change what a name resolves to
update the index afterwards (`LibraryIndex.sync`, in `indexing`).

`SkillWriter` is handed what it needs (the directory, the reader, the problem log, the library's lock and
its index); `rvlab.library.store.SkillLibrary` holds one and serves its write methods.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator

from rvlab.library import dirlayout
from rvlab.library.atomic import atomic_create_bytes, atomic_write_text
from rvlab.library.errors import LibraryError, LibraryUnreadable, SidecarError, SkillNotFound
from rvlab.library.indexing import LibraryIndex
from rvlab.library.problems import ProblemLog
from rvlab.library.reading import SkillReader
from rvlab.library.records import Provenance, SkillRecord, Verification
from rvlab.library.refs import parse_ref
from rvlab.library.skillfile import parse_skill


def _as_provenance(provenance: Provenance | dict[str, Any] | None) -> Provenance:
    if provenance is None:
        return Provenance()
    if isinstance(provenance, Provenance):
        return Provenance.from_dict(provenance.to_dict())  # a copy: the caller's object stays untouched
    return Provenance.from_dict(dict(provenance))


class SkillWriter:
    """The write path of a library; see the module docstring."""

    def __init__(self, root: Path, reader: SkillReader, problems: ProblemLog, lock: threading.RLock,
                 index: LibraryIndex) -> None:
        self.root = root
        self.reader = reader
        self.problems = problems
        self.index = index
        self._lock = lock
        self._write_depth = 0

    @contextlib.contextmanager
    def write_lock(self) -> Iterator[None]:
        """Serialise writers: threads by an RLock, processes by flock on `<library>/.write-lock`."""
        with self._lock:
            if self._write_depth:  # re-entered by the same thread: the flock is already ours
                self._write_depth += 1
                try:
                    yield
                finally:
                    self._write_depth -= 1
                return
            try:
                fh = open(self.root / dirlayout.WRITE_LOCK, "a+")
            except OSError as exc:
                raise LibraryUnreadable(f"cannot write to the library directory {self.root}: "
                                        f"{exc.strerror or exc}") from None
            try:
                fcntl.flock(fh, fcntl.LOCK_EX)
                self._write_depth = 1
                yield
            finally:
                self._write_depth = 0
                fcntl.flock(fh, fcntl.LOCK_UN)
                fh.close()

    def write_sidecar(self, record: SkillRecord) -> None:
        """Write a sidecar; a damaged one in the way is moved to quarantine first, never overwritten."""
        path = dirlayout.sidecar_path(self.root, record.name, record.version)
        if path.exists():
            try:
                self.reader.read_sidecar(record.name, record.version)
            except SidecarError:
                moved = dirlayout.move_aside(self.root, path, dirlayout.QUARANTINE_DIR, dirlayout.stamp())
                self.problems.note(f"{path}: damaged; kept as {moved} and rewritten")
        try:
            atomic_write_text(path, json.dumps(record.to_dict(), indent=2, sort_keys=False) + "\n")
        except OSError as exc:
            raise LibraryError(f"cannot write {path}: {exc.strerror or exc}") from None

    def add(
        self,
        source: str,
        provenance: Provenance | dict[str, Any] | None = None,
        *,
        verified: bool | Verification | None = True,
        index: bool = True,
        counts: tuple[int, int] = (0, 0),
        where: str = "skill",
    ) -> SkillRecord:
        """Store `source` as the next version of the skill its SKILL_METADATA names.

        The loop calls this only after a verified attempt, hence `verified=True` by default (recorded as
        a passing verification now); pass a Verification to record a specific run, or None for "never run".
        Code identical to a stored version of the same name is not stored twice: that version is returned
        (with the new verification recorded). Raises InvalidSkill if the file is not a skill module.
        """
        parsed = parse_skill(source, where)
        prov = _as_provenance(provenance)
        if prov.source not in ("seed", "learned", "imported", "recovered"):
            prov.extra.setdefault("source_detail", prov.source)
            prov.source = "imported"
        verification: Verification | None
        if isinstance(verified, Verification):
            verification = verified
        elif verified is None:
            verification = None
        else:
            verification = Verification(time=time.time(), ok=bool(verified), scene=prov.scene, seed=prov.seed,
                                        ended="returned" if verified else None)
        name = parsed.name
        if index:
            self.index.open_index()  # opened first: if another process holds it, fail before anything is written
        with self.write_lock():
            for existing in self.reader.records(name):
                if existing.sha256 == parsed.sha256 and self._code_sha(name, existing.version) == parsed.sha256:
                    if verification is not None:
                        existing.last_verified = verification
                        self.write_sidecar(existing)
                        if index:
                            self.index.sync([name])
                    return existing
            directory = self.reader.skills_dir / name
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise LibraryError(f"cannot create {directory}: {exc.strerror or exc}") from None
            version = max(self.reader.versions(name), default=0) + 1
            data = source.encode("utf-8")
            try:
                while not atomic_create_bytes(dirlayout.code_path(self.root, name, version), data):
                    version += 1  # another writer took this number first: never overwrite
            except OSError as exc:
                raise LibraryError(f"cannot write to {directory}: {exc.strerror or exc}") from None
            record = SkillRecord.from_parsed(parsed, version, prov)
            record.last_verified = verification
            record.uses, record.successes = counts
            self.write_sidecar(record)
        if index:
            self.index.sync([name])
            if self.index.is_shared:  # a version that lost its number to another library's is kept as the next
                record = next((r for r in self.reader.records(name) if r.sha256 == record.sha256), record)
        return record

    def _code_sha(self, name: str, version: int) -> str:
        from rvlab.library.skillfile import sha256_text

        try:
            return sha256_text(self.reader.read_source(name, version))
        except LibraryError:
            return ""

    def remove(self, ref: str, *, index: bool = True) -> list[SkillRecord]:
        """Remove all versions of a name, or `name@N`. Files go to `<library>/trash/`, not oblivion."""
        name, pinned = parse_ref(ref)
        if index:
            self.index.open_index()  # fail before moving anything if the index cannot be updated
        with self.write_lock():
            versions = self.reader.versions(name)
            if not versions:
                raise SkillNotFound(f"no skill named {name!r} in {self.root}")
            if pinned is not None and pinned not in versions:
                raise SkillNotFound(f"{name} has no version {pinned}; stored versions: "
                                    + ", ".join(map(str, versions)))
            targets = [pinned] if pinned is not None else versions
            removed = []
            batch = dirlayout.stamp()
            for v in targets:
                with contextlib.suppress(LibraryError):
                    removed.append(self.reader.load(name, v))
                for path in (dirlayout.sidecar_path(self.root, name, v), dirlayout.code_path(self.root, name, v)):
                    if path.exists():
                        dirlayout.move_aside(self.root, path, dirlayout.TRASH_DIR, batch)
            directory = self.reader.skills_dir / name
            with contextlib.suppress(OSError):
                if not any(directory.iterdir()):
                    directory.rmdir()
            if self.index.is_shared and index:  # removed from the shared library, not only from this cache
                self.index.shared().delete(name, targets, removed)
        if index:
            self.index.sync([name])
        return removed

    def _update(self, name: str, version: int, change: Callable[[SkillRecord], None]) -> SkillRecord:
        with self.write_lock():
            if version not in self.reader.versions(name):
                raise SkillNotFound(f"{name} has no version {version}")
            record = self.reader.load(name, version)
            change(record)
            self.write_sidecar(record)
        return record

    def record_use(self, ref: str, ok: bool, version: int | None = None) -> SkillRecord | None:
        """Count one use (and a success if `ok`) of a version; never raises into the caller's loop."""
        try:
            record = self.reader.get(ref, version)

            def bump(r: SkillRecord) -> None:
                r.uses += 1
                r.successes += 1 if ok else 0

            return self._update(record.name, record.version, bump)
        except LibraryError as exc:
            self.problems.note(f"could not count a use of {ref}: {exc}")
            return None

    def record_verification(self, name: str, version: int, verification: Verification, *,
                            index: bool = True) -> SkillRecord:
        """Store the outcome of a re-run; may change which version a bare name resolves to."""
        if index:
            self.index.open_index()
        record = self._update(name, version, lambda r: setattr(r, "last_verified", verification))
        if index:
            self.index.sync([name])
        return record

    def write_record(self, record: SkillRecord) -> None:
        """Overwrite a version's sidecar (doctor's repairs); the code file must exist."""
        with self.write_lock():
            if not dirlayout.code_path(self.root, record.name, record.version).exists():
                raise SkillNotFound(f"{record.ref}: no code file")
            self.write_sidecar(record)
