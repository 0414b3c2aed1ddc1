"""A library shared through a Qdrant server: the collection holds every stored version, complete.

Why: with only an index on the server, a second machine saw hits whose files it did not have and skipped
them. Here each point carries what another machine needs to use the skill (its code, its sidecar record
with metadata, provenance and last verification, version, sha256, when and by which library it was
stored), so a library directory is a cache of the server: `sync` brings the two into agreement, after
which listing, showing, searching and running read the cached files exactly as in a private library.

A point is one version: its id comes from (name, version, sha256), so two different codes can never land
on one point and nothing stored is ever overwritten by other code. Its vector is the description's
embedding, so search runs on the same points (one name may have several; the store keeps the best).

Conflicts, e.g. two machines that both stored different code as `stack@2` while apart: per (name, N) the
point stored first (`stored_at`, then sha256 to break a tie) keeps the number for everyone; a directory
whose own name@N lost keeps its code as a new version (the next free number) and shares it under that.
The same code under any number is the same version and is not stored twice.

Trust: what comes from the server is hostile code like any generated skill. A point is taken only if its
code hashes to its sha256 and agrees with its record (same name, version and hash), its name is a skill
name (so it cannot name a path outside the cache) and it is at most MAX_SOURCE_CHARS long. It is written to
the cache as files, never imported or run here; it runs only through the sandbox, which reads it back
through the sha256 check every stored skill gets. A hash proves the code arrived as stored, not who stored
it: a server you share is a server whose code you let into your sandbox.
"""

from __future__ import annotations

import hashlib
import time
import uuid
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ContextManager, Iterable, Protocol

from rvlab.library import dirlayout
from rvlab.library.atomic import atomic_create_bytes
from rvlab.library.embeddings import DIMENSION, MODEL_NAME
from rvlab.library.errors import LibraryError, SidecarError
from rvlab.library.records import SkillRecord
from rvlab.library.skillfile import valid_name

if TYPE_CHECKING:
    from rvlab.library.index import SkillIndex


class HoldingLibrary(Protocol):
    """What a shared library uses of the `SkillLibrary` that holds it (rvlab.library.store, which imports this
    module when it meets a server: not imported here)."""

    root: Any
    library_id: str
    embedder: Any

    def names(self) -> list[str]: ...
    def records(self, name: str) -> list[SkillRecord]: ...
    def verified_source(self, record: SkillRecord) -> str: ...
    def write_lock(self) -> ContextManager[Any]: ...
    def write_sidecar(self, record: SkillRecord) -> Any: ...
    def note(self, text: str) -> None: ...


POINT_KIND = "skill_version"
REMOVED_KIND = "skill_removed"
"""A tombstone: `skills rm` of a version in one library, so other caches drop their copy instead of sharing
it again. A later store of the same code at the same number deletes it."""
MAX_SOURCE_CHARS = 200_000
_VERSION_NS = uuid.UUID("3f0c2a55-8d4e-4b8e-9a0e-5a7d2c1b9e47")


class PointRejected(ValueError):
    """A point from the server that is not taken into the cache; the message says why."""


def version_point_id(name: str, version: int, sha256: str) -> str:
    return str(uuid.uuid5(_VERSION_NS, f"{name}@{version}#{sha256}"))


def removed_point_id(name: str, version: int, sha256: str) -> str:
    return str(uuid.uuid5(_VERSION_NS, f"removed:{name}@{version}#{sha256}"))


@dataclass(frozen=True)
class SharedVersion:
    """One version as the server holds it."""

    record: SkillRecord
    source: str
    stored_at: float
    origin: str  # the id of the library that stored it first

    @property
    def name(self) -> str:
        return self.record.name

    @property
    def version(self) -> int:
        return self.record.version

    @property
    def sha256(self) -> str:
        return self.record.sha256

    @property
    def point_id(self) -> str:
        return version_point_id(self.name, self.version, self.sha256)

    def payload(self) -> dict[str, Any]:
        r = self.record
        return {"kind": POINT_KIND, "name": r.name, "version": r.version, "sha256": r.sha256,
                "description": r.description, "tags": list(r.tags), "model": MODEL_NAME, "source": self.source,
                "record": r.to_dict(), "stored_at": self.stored_at, "origin": self.origin}

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> "SharedVersion":
        """Check a point before anything of it reaches the disk; PointRejected names what is wrong."""
        name, version, sha = payload.get("name"), payload.get("version"), payload.get("sha256")
        label = f"{name}@{version}"
        if not isinstance(name, str) or not valid_name(name):
            raise PointRejected(f"point named {str(name)[:60]!r}: not a skill name")
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise PointRejected(f"{label}: the version is not a positive number")
        source = payload.get("source")
        if not isinstance(source, str):
            raise PointRejected(f"{label}: carries no code (stored by an rvlab that shared only an index?)")
        if len(source) > MAX_SOURCE_CHARS:
            raise PointRejected(f"{label}: the code is {len(source)} characters, more than {MAX_SOURCE_CHARS}")
        actual = hashlib.sha256(source.encode("utf-8")).hexdigest()
        if actual != sha:
            raise PointRejected(f"{label}: the code does not match the sha256 it was stored with")
        try:
            record = SkillRecord.from_dict(payload.get("record"))
        except SidecarError as exc:
            raise PointRejected(f"{label}: its record is not a valid sidecar ({exc})") from None
        if (record.name, record.version, record.sha256) != (name, version, sha):
            raise PointRejected(f"{label}: its record describes {record.ref} with another sha256")
        stored_at = payload.get("stored_at")
        return cls(record, source, float(stored_at) if isinstance(stored_at, (int, float)) else 0.0,
                   str(payload.get("origin", "")))


def winners(versions: Iterable[SharedVersion]) -> dict[int, SharedVersion]:
    """Per version number, the point that keeps it: the first stored (then the lower sha256)."""
    out: dict[int, SharedVersion] = {}
    for v in versions:
        best = out.get(v.version)
        if best is None or (v.stored_at, v.sha256) < (best.stored_at, best.sha256):
            out[v.version] = v
    return out


class SharedLibrary:
    """The store's side of a server: fetch points, take them into the cache, share the cache's versions."""

    def __init__(self, library: HoldingLibrary, index: "SkillIndex") -> None:
        self.library = library
        self.index = index
        self.removed: dict[str, dict[tuple[Any, Any], float]] = {}

    def fetch(self, name: str | None = None) -> dict[str, list[SharedVersion]]:
        """The server's versions by name (of one name if given); rejected points are noted, not returned.
        Tombstones are kept in `self.removed` as {name: {(version, sha256): removed_at}}."""
        out: dict[str, list[SharedVersion]] = {}
        for payload in self.index.payloads(name):
            if payload.get("kind") == REMOVED_KIND:
                when = payload.get("removed_at")
                key = (payload.get("version"), payload.get("sha256"))
                self.removed.setdefault(str(payload.get("name")), {})[key] = \
                    float(when) if isinstance(when, (int, float)) else 0.0
                continue
            if payload.get("kind") != POINT_KIND:
                continue  # e.g. an index point of an older rvlab: it carries no code to take
            try:
                version = SharedVersion.from_payload(payload)
            except PointRejected as exc:
                self.library.note(f"shared library {self.index.config.where}: a point was not taken: {exc}")
                continue
            out.setdefault(version.name, []).append(version)
        return out

    def sync(self, names: Iterable[str] | None = None, *, refresh: bool = False) -> int:
        """Bring cache and server into agreement for `names` (None: every name on either side).

        Returns how many versions were taken from the server. With `refresh`, every cached version is
        written to the server again (re-embedded: `skills reindex`)."""
        lib = self.library
        server = self.fetch() if names is None else {n: self.fetch(n).get(n, []) for n in set(names)}
        todo = sorted(set(server) | (set(lib.names()) if names is None else set(names)))
        taken, pushed = 0, []
        with lib.write_lock():
            for name in todo:
                got, shared = self._reconcile(name, server.get(name, []), refresh)
                taken += got
                pushed += [name] if shared else []
            for name in pushed:  # another library may have stored the same name@N a moment before us
                self._reconcile(name, self.fetch(name).get(name, []), False)
        return taken

    def _reconcile(self, name: str, shared: list[SharedVersion], refresh: bool) -> tuple[int, bool]:
        """One name: renumber cached versions that lost their number, take the server's versions the cache
        lacks, share the cache's versions the server lacks, and the newer verification of each version wins.
        Returns (versions taken, whether any were shared)."""
        lib = self.library
        keep = winners(shared)
        by_sha = {v.sha256: v.version for v in keep.values()}
        local = {r.version: r for r in lib.records(name)}
        gone = self.removed.get(name, {})
        for version, record in sorted(local.items()):
            removed_at = gone.get((version, record.sha256))
            # only a copy made before the removal goes: the same code stored again since is meant to stay
            if removed_at is not None and version not in keep and record.provenance.timestamp <= removed_at:
                self._trash(record)
                del local[version]
        for version, record in sorted(local.items()):
            held = keep.get(version)
            if held is None or held.sha256 == record.sha256:
                continue
            target = by_sha.get(record.sha256)
            if target is None or target in local:
                target = max(set(local) | {v.version for v in shared}) + 1
            moved = self._renumber(record, target)
            lib.note(f"{name}@{version} of this library conflicted with the shared {name}@{version} (other code, "
                      f"stored first by another library); kept as {name}@{target}")
            self.index.delete_where(name, version, record.sha256)  # its own losing point, if it made one
            del local[version]
            local[target] = moved
        taken = 0
        for version, held in sorted(keep.items()):
            if version not in local and (record := self._take(held)) is not None:
                local[version] = record
                taken += 1
        pushes = [r for v, r in sorted(local.items()) if refresh or v not in keep]
        self._push(pushes)
        for version, record in local.items():
            if version in keep and not refresh:
                self._newer_verification(record, keep[version].record)
        return taken, bool(pushes)

    def _newer_verification(self, mine: SkillRecord, theirs: SkillRecord) -> None:
        """The same code on both sides: whichever was verified later tells the other (uses stay local)."""
        def when(r: SkillRecord) -> float:
            return r.last_verified.time if r.last_verified else -1.0

        if when(mine) > when(theirs):
            self.index.set_payload(version_point_id(mine.name, mine.version, mine.sha256), {"record": mine.to_dict()})
        elif when(theirs) > when(mine):
            mine.last_verified = theirs.last_verified
            self.library.write_sidecar(mine)

    def _take(self, held: SharedVersion) -> SkillRecord | None:
        """Write a checked version into the cache, never over an existing file (a damaged cached copy stays
        for `skills doctor`); None if it could not be written."""
        lib = self.library
        path = dirlayout.code_path(lib.root, held.name, held.version)
        path.parent.mkdir(parents=True, exist_ok=True)
        if not atomic_create_bytes(path, held.source.encode("utf-8")):
            lib.note(f"{held.name}@{held.version}: not taken from the shared library: {path} exists and is "
                      "not readable as that version; `rvlab skills doctor` repairs it")
            return None
        record = SkillRecord.from_dict(held.record.to_dict())
        lib.write_sidecar(record)
        return record

    def _trash(self, record: SkillRecord) -> None:
        """Another library removed this version from the shared library: the cache lets it go (to trash)."""
        lib = self.library
        batch = dirlayout.stamp()
        for path in (dirlayout.sidecar_path(lib.root, record.name, record.version),
                     dirlayout.code_path(lib.root, record.name, record.version)):
            if path.exists():
                dirlayout.move_aside(lib.root, path, dirlayout.TRASH_DIR, batch)
        lib.note(f"{record.ref} was removed from the shared library by another library; moved to "
                  f"{lib.root / dirlayout.TRASH_DIR / batch}")

    def _renumber(self, record: SkillRecord, target: int) -> SkillRecord:
        """Move a cached version to number `target` (code first, so it is never absent; never overwriting)."""
        lib = self.library
        old_code = dirlayout.code_path(lib.root, record.name, record.version)
        data = lib.verified_source(record).encode("utf-8")
        if not atomic_create_bytes(dirlayout.code_path(lib.root, record.name, target), data):
            raise LibraryError(f"{record.name}@{target} exists: cannot renumber {record.ref} to it")
        moved = SkillRecord.from_dict(record.to_dict() | {"version": target})
        lib.write_sidecar(moved)
        dirlayout.sidecar_path(lib.root, record.name, record.version).unlink(missing_ok=True)
        old_code.unlink(missing_ok=True)
        return moved

    def _push(self, records: list[SkillRecord]) -> None:
        if not records:
            return
        lib = self.library
        vectors = lib.embedder.embed([r.description for r in records])
        now = time.time()
        points = []
        for record, vector in zip(records, vectors, strict=True):
            shared = SharedVersion(record, lib.verified_source(record), now, lib.library_id)
            points.append((shared.point_id, vector, shared.payload()))
        self.index.put(points)
        self.index.delete_ids([removed_point_id(r.name, r.version, r.sha256) for r in records])

    def delete(self, name: str, versions: list[int], removed: list[SkillRecord]) -> None:
        """`skills rm` in a shared library: the versions' points go, and a tombstone for each removed code
        tells the other caches to let their copy go rather than share it again."""
        for version in versions:
            self.index.delete_where(name, version)
        marker = [1.0] + [0.0] * (DIMENSION - 1)  # a tombstone is never meant to be found by meaning
        now = time.time()
        self.index.put([(removed_point_id(r.name, r.version, r.sha256), marker,
                         {"kind": REMOVED_KIND, "name": r.name, "version": r.version, "sha256": r.sha256,
                          "removed_at": now, "origin": self.library.library_id}) for r in removed])
