"""The skill library: versioned skill files with sidecars (the truth) plus a rebuildable vector index.

`SkillLibrary` is what the loop, the lab and the CLI use, and it is the sandbox's `SkillSource`
(`names()`, `source(name)`). Reading needs only the files, so `skills list` works while another process
holds the embedded index; the index (and the embedding model) are opened on first search or write.

Which version a bare name means: the newest whose last verification passed; failing that the newest never
verified (e.g. just seeded); failing that the newest. `name@N` pins a version.
"""

from __future__ import annotations

import contextlib
import difflib
import fcntl
import hashlib
import json
import os
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from rvlab.library import layout
from rvlab.library.atomic import atomic_create_bytes, atomic_write_text
from rvlab.library.errors import (
    IndexUnavailable,
    LibraryError,
    LibraryLocked,
    LibraryUnreadable,
    SidecarError,
    SkillDamaged,
    SkillNotFound,
)
from rvlab.library.index import COLLECTION, IndexConfig, IndexEntry, SkillIndex, acquire_index, release_index
from rvlab.library.records import Provenance, SearchHit, SkillRecord, Verification
from rvlab.library.skillfile import parse_skill, valid_name

LIBRARY_FORMAT = 1
Progress = Callable[[int, int], None]
"""Called as progress(done, total) during long operations (reindex)."""


def default_seed_dir() -> Path:
    from rvlab.config import REPO_ROOT

    return REPO_ROOT / "skills"


def parse_ref(ref: str) -> tuple[str, int | None]:
    """`name` -> (name, None); `name@2` or `name@v2` -> (name, 2). Raises SkillNotFound on nonsense."""
    name, sep, ver = ref.strip().partition("@")
    if not valid_name(name):
        raise SkillNotFound(f"{ref!r} is not a skill name (letters, digits and underscores; NAME or NAME@VERSION)")
    if not sep:
        return name, None
    ver = ver[1:] if ver[:1] in ("v", "V") else ver
    if not ver.isdigit() or int(ver) < 1:
        raise SkillNotFound(f"{ref!r}: the version after @ must be a positive number, e.g. {name}@2")
    return name, int(ver)


def resolve(records: list[SkillRecord]) -> SkillRecord | None:
    """The version a bare name means (see the module docstring)."""
    for status in ("verified", "unverified", "failed"):
        candidates = [r for r in records if r.status == status]
        if candidates:
            return max(candidates, key=lambda r: r.version)
    return None


def _as_provenance(provenance: Provenance | dict[str, Any] | None) -> Provenance:
    if provenance is None:
        return Provenance()
    if isinstance(provenance, Provenance):
        return Provenance.from_dict(provenance.to_dict())  # a copy: the caller's object stays untouched
    return Provenance.from_dict(dict(provenance))


class SkillLibrary:
    """A library directory. Thread-safe; writes also take a file lock so two processes never interleave."""

    def __init__(
        self,
        root: Path | str,
        *,
        qdrant_url: str = "",
        qdrant_api_key: str = "",
        qdrant_collection: str = "",
        seed_dir: Path | None = None,
        embedder: Any = None,
        default_k: int = 3,
    ) -> None:
        self.root = Path(root).expanduser()
        self.qdrant_url = qdrant_url
        self.qdrant_api_key = qdrant_api_key
        self.qdrant_collection = qdrant_collection
        self._shared_tried = True  # server mode: the first read of the files syncs the cache once (after _open)
        self.default_k = default_k
        self._embedder = embedder
        self._index: SkillIndex | None = None
        self._lock = threading.RLock()
        self._write_depth = 0
        self.problems: list[str] = []
        """Damage noticed while reading (damaged sidecars, stale index hits); `doctor` repairs them."""
        self.manifest: dict[str, Any] = {}
        self.created = self._open(seed_dir)
        self._shared_tried = False

    @classmethod
    def from_settings(cls, settings: Any, *, seed_dir: Path | None | str = "default") -> "SkillLibrary":
        """The library the settings point at (`--library`, `--qdrant-url`); new ones get the repo's seeds."""
        seeds = default_seed_dir() if seed_dir == "default" else seed_dir
        return cls(
            settings.library_dir,
            qdrant_url=settings.library.qdrant_url,
            qdrant_api_key=settings.library.qdrant_api_key,
            qdrant_collection=settings.library.qdrant_collection,
            seed_dir=seeds,  # type: ignore[arg-type]
            default_k=max(1, settings.loop.top_k),
        )

    # -- opening -------------------------------------------------------------------------------------

    @property
    def skills_dir(self) -> Path:
        return self.root / layout.SKILLS_DIR

    @property
    def library_id(self) -> str:
        return str(self.manifest.get("id", ""))

    def _open(self, seed_dir: Path | None) -> bool:
        """Open an existing library or create (and seed) a new one; True if created."""
        root = self.root
        if root.exists() and not root.is_dir():
            raise LibraryUnreadable(f"the library path {root} exists but is not a directory")
        try:
            entries = {p.name for p in root.iterdir()} if root.exists() else None
        except PermissionError:
            raise LibraryUnreadable(f"cannot read the library directory {root}: permission denied") from None
        except OSError as exc:
            raise LibraryUnreadable(f"cannot read the library directory {root}: {exc.strerror or exc}") from None
        if entries is not None and (self.skills_dir.exists() and not os.access(self.skills_dir, os.R_OK | os.X_OK)):
            raise LibraryUnreadable(f"cannot read {self.skills_dir}: permission denied")
        if entries and layout.LIBRARY_FILE not in entries and layout.SKILLS_DIR not in entries:
            raise LibraryUnreadable(
                f"{root} is not an rvlab skill library (no {layout.LIBRARY_FILE} or {layout.SKILLS_DIR}/) and is "
                "not empty; point --library at an existing library or a new or empty directory")
        created = not entries
        try:
            self.skills_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LibraryUnreadable(f"cannot create the library directory {root}: {exc.strerror or exc}") from None
        manifest_path = root / layout.LIBRARY_FILE
        if manifest_path.exists():
            try:
                self.manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
                if not isinstance(self.manifest, dict):
                    raise ValueError("not an object")
            except PermissionError:
                raise LibraryUnreadable(f"cannot read {manifest_path}: permission denied") from None
            except (ValueError, OSError) as exc:
                self.manifest = {}
                self.problems.append(f"{manifest_path}: damaged ({exc}); `rvlab skills doctor` rewrites it")
        else:
            self.manifest = self._new_manifest()
            self._write_manifest()
        if created and seed_dir is not None:
            from rvlab.library.seeds import seed_library

            seed_library(self, Path(seed_dir))
        return created

    @staticmethod
    def _new_manifest() -> dict[str, Any]:
        return {"format": LIBRARY_FORMAT, "id": uuid.uuid4().hex, "created": time.time(), "kind": "rvlab-library"}

    def _write_manifest(self) -> None:
        try:
            atomic_write_text(self.root / layout.LIBRARY_FILE, json.dumps(self.manifest, indent=2) + "\n")
        except OSError as exc:
            raise LibraryUnreadable(f"cannot write to the library directory {self.root}: "
                                    f"{exc.strerror or exc}") from None

    def close(self) -> None:
        """Release the index (and its lock in local mode). The library stays usable; it reopens on demand."""
        with self._lock:
            if self._index is not None:
                release_index(self._index)
                self._index = None

    def __enter__(self) -> "SkillLibrary":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading: the files ---------------------------------------------------------------------------

    def names(self) -> list[str]:
        """Skill names with at least one stored version (SkillSource); in server mode after the cache's sync."""
        self._ensure_shared()
        try:
            dirs = sorted(p for p in self.skills_dir.iterdir() if p.is_dir() and valid_name(p.name))
        except FileNotFoundError:
            return []
        except OSError as exc:
            raise LibraryUnreadable(f"cannot read {self.skills_dir}: {exc.strerror or exc}") from None
        return [d.name for d in dirs if self.versions(d.name)]

    def versions(self, name: str) -> list[int]:
        """Stored versions of `name`, ascending. A version exists when its code file does."""
        self._ensure_shared()
        directory = self.skills_dir / name
        try:
            files = list(directory.iterdir())
        except (FileNotFoundError, NotADirectoryError):
            return []
        except OSError as exc:
            raise LibraryUnreadable(f"cannot read {directory}: {exc.strerror or exc}") from None
        out = []
        for f in files:
            m = layout.VERSION_FILE_RE.match(f.name)
            if m and m.group(2) == "py":
                out.append(int(m.group(1)))
        return sorted(out)

    def read_source(self, name: str, version: int) -> str:
        """The code file as it is on disk, unchecked (doctor's view); everything that serves a skill goes
        through `load` / `verified_source`, which compare it with the sidecar's sha256 first."""
        path = layout.code_path(self.root, name, version)
        try:
            return path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise SkillNotFound(f"{name}@{version}: {path} does not exist") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise LibraryError(f"cannot read {path}: {exc}") from None

    def verified_source(self, record: SkillRecord) -> str:
        """The code of `record`'s version, after checking it against the sha256 its sidecar recorded.

        Why on every read: a truncated or emptied file still parses often enough to be listed, searched and
        run; only the hash says it is not what was verified. A mismatch raises SkillDamaged (and is noted)."""
        path = layout.code_path(self.root, record.name, record.version)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise SkillNotFound(f"{record.ref}: {path} does not exist") from None
        except OSError as exc:
            raise LibraryError(f"cannot read {path}: {exc.strerror or exc}") from None
        expected = record.sha256
        if expected and hashlib.sha256(data).hexdigest() != expected:
            problem = (f"{record.ref}: {path} does not match the sha256 its sidecar recorded ({expected[:12]}...): "
                       "truncated, emptied or edited after it was stored; it is not served until "
                       "`rvlab skills doctor` restores it (from the run that produced it, or --from an export)")
            self._note(problem)
            raise SkillDamaged(problem)
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise LibraryError(f"cannot read {path}: {exc}") from None

    def read_sidecar(self, name: str, version: int) -> SkillRecord:
        """The stored sidecar as is; SidecarError if missing or damaged (doctor repairs)."""
        path = layout.sidecar_path(self.root, name, version)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise SidecarError(f"{path}: sidecar missing") from None
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise SidecarError(f"{path}: not readable JSON ({exc})") from None
        try:
            record = SkillRecord.from_dict(data)
        except SidecarError as exc:
            raise SidecarError(f"{path}: {exc}") from None
        if record.name != name or record.version != version:
            raise SidecarError(f"{path}: says {record.name}@{record.version}, but its location says {name}@{version}")
        return record

    def load(self, name: str, version: int) -> SkillRecord:
        """A version's record. A damaged or missing sidecar is rebuilt in memory from the code (and noted in
        `problems`), so one bad file never hides a skill; the code file itself must be readable."""
        try:
            record = self.read_sidecar(name, version)
        except SidecarError as exc:
            source = self.read_source(name, version)
            parsed = parse_skill(source, str(layout.code_path(self.root, name, version)))
            record = SkillRecord.from_parsed(parsed, version, Provenance(source="recovered"))
            record.name = name
            self._note(f"{exc}; using the code's own metadata (run `rvlab skills doctor` to repair)")
            return record
        self.verified_source(record)  # SkillDamaged when the code is not what the sidecar describes
        return record

    def _note(self, problem: str) -> None:
        with self._lock:
            if problem not in self.problems:
                self.problems.append(problem)

    def records(self, name: str) -> list[SkillRecord]:
        """Every readable version of `name`, ascending; unreadable ones are noted in `problems`."""
        out = []
        for v in self.versions(name):
            try:
                out.append(self.load(name, v))
            except LibraryError as exc:
                self._note(str(exc))
        return out

    def get(self, ref: str, version: int | None = None) -> SkillRecord:
        """`get("name")` (resolved version), `get("name@2")` or `get("name", 2)`; SkillNotFound otherwise."""
        name, pinned = parse_ref(ref)
        pinned = version if version is not None else pinned
        versions = self.versions(name)
        if self.qdrant_url and (not versions or (pinned is not None and pinned not in versions)):
            self._pull([name])  # stored elsewhere since this cache last synced?
            versions = self.versions(name)
        if not versions:
            close = difflib.get_close_matches(name, self.names(), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else "; see `rvlab skills list`"
            raise SkillNotFound(f"no skill named {name!r} in {self.root}{hint}")
        if pinned is not None:
            if pinned not in versions:
                raise SkillNotFound(f"{name} has no version {pinned}; stored versions: "
                                    + ", ".join(f"{name}@{v}" for v in versions))
            return self.load(name, pinned)
        record = resolve(self.records(name))
        if record is None:
            raise LibraryError(f"no readable version of {name} in {self.skills_dir / name}; run `rvlab skills doctor`")
        return record

    def source(self, ref: str) -> str | None:
        """The code a bare name resolves to, or the pinned `name@N` (SkillSource); None if there is none, or
        if its code does not match its sidecar's sha256 (noted in `problems`)."""
        try:
            record = self.get(ref)
            return self.verified_source(record)
        except LibraryError:
            return None

    def list(self) -> list[SkillRecord]:
        """The resolved version of every skill, by name."""
        out = []
        for name in self.names():
            record = resolve(self.records(name))
            if record is not None:
                out.append(record)
        return out

    def all_records(self) -> list[SkillRecord]:
        return [r for name in self.names() for r in self.records(name)]

    def __len__(self) -> int:
        return len(self.names())

    def __contains__(self, ref: object) -> bool:
        return isinstance(ref, str) and self.source(ref) is not None

    # -- writing --------------------------------------------------------------------------------------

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
                fh = open(self.root / layout.WRITE_LOCK, "a+")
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

    def _write_record(self, record: SkillRecord) -> None:
        """Write a sidecar; a damaged one in the way is moved to quarantine first, never overwritten."""
        path = layout.sidecar_path(self.root, record.name, record.version)
        if path.exists():
            try:
                self.read_sidecar(record.name, record.version)
            except SidecarError:
                moved = layout.move_aside(self.root, path, layout.QUARANTINE_DIR, layout.stamp())
                self._note(f"{path}: damaged; kept as {moved} and rewritten")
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
            self.index  # opened first: if another process holds it, fail before anything is written
        with self.write_lock():
            for existing in self.records(name):
                if existing.sha256 == parsed.sha256 and self._code_sha(name, existing.version) == parsed.sha256:
                    if verification is not None:
                        existing.last_verified = verification
                        self._write_record(existing)
                        if index:
                            self.sync_index([name])
                    return existing
            directory = self.skills_dir / name
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise LibraryError(f"cannot create {directory}: {exc.strerror or exc}") from None
            version = max(self.versions(name), default=0) + 1
            data = source.encode("utf-8")
            try:
                while not atomic_create_bytes(layout.code_path(self.root, name, version), data):
                    version += 1  # another writer took this number first: never overwrite
            except OSError as exc:
                raise LibraryError(f"cannot write to {directory}: {exc.strerror or exc}") from None
            record = SkillRecord.from_parsed(parsed, version, prov)
            record.last_verified = verification
            record.uses, record.successes = counts
            self._write_record(record)
        if index:
            self.sync_index([name])
            if self.qdrant_url:  # a version that lost its number to another library's is kept as the next
                record = next((r for r in self.records(name) if r.sha256 == record.sha256), record)
        return record

    def _code_sha(self, name: str, version: int) -> str:
        from rvlab.library.skillfile import sha256_text

        try:
            return sha256_text(self.read_source(name, version))
        except LibraryError:
            return ""

    def remove(self, ref: str, *, index: bool = True) -> list[SkillRecord]:
        """Remove all versions of a name, or `name@N`. Files go to `<library>/trash/`, not oblivion."""
        name, pinned = parse_ref(ref)
        if index:
            self.index  # fail before moving anything if the index cannot be updated
        with self.write_lock():
            versions = self.versions(name)
            if not versions:
                raise SkillNotFound(f"no skill named {name!r} in {self.root}")
            if pinned is not None and pinned not in versions:
                raise SkillNotFound(f"{name} has no version {pinned}; stored versions: "
                                    + ", ".join(map(str, versions)))
            targets = [pinned] if pinned is not None else versions
            removed = []
            batch = layout.stamp()
            for v in targets:
                with contextlib.suppress(LibraryError):
                    removed.append(self.load(name, v))
                for path in (layout.sidecar_path(self.root, name, v), layout.code_path(self.root, name, v)):
                    if path.exists():
                        layout.move_aside(self.root, path, layout.TRASH_DIR, batch)
            directory = self.skills_dir / name
            with contextlib.suppress(OSError):
                if not any(directory.iterdir()):
                    directory.rmdir()
            if self.qdrant_url and index:  # removed from the shared library, not only from this cache
                self._shared().delete(name, targets, removed)
        if index:
            self.sync_index([name])
        return removed

    def _update(self, name: str, version: int, change: Callable[[SkillRecord], None]) -> SkillRecord:
        with self.write_lock():
            if version not in self.versions(name):
                raise SkillNotFound(f"{name} has no version {version}")
            record = self.load(name, version)
            change(record)
            self._write_record(record)
        return record

    def record_use(self, ref: str, ok: bool, version: int | None = None) -> SkillRecord | None:
        """Count one use (and a success if `ok`) of a version; never raises into the caller's loop."""
        try:
            record = self.get(ref, version)

            def bump(r: SkillRecord) -> None:
                r.uses += 1
                r.successes += 1 if ok else 0

            return self._update(record.name, record.version, bump)
        except LibraryError as exc:
            self._note(f"could not count a use of {ref}: {exc}")
            return None

    def record_verification(self, name: str, version: int, verification: Verification, *,
                            index: bool = True) -> SkillRecord:
        """Store the outcome of a re-run; may change which version a bare name resolves to."""
        if index:
            self.index
        record = self._update(name, version, lambda r: setattr(r, "last_verified", verification))
        if index:
            self.sync_index([name])
        return record

    def write_record(self, record: SkillRecord) -> None:
        """Overwrite a version's sidecar (doctor's repairs); the code file must exist."""
        with self.write_lock():
            if not layout.code_path(self.root, record.name, record.version).exists():
                raise SkillNotFound(f"{record.ref}: no code file")
            self._write_record(record)

    # -- the index ------------------------------------------------------------------------------------

    @property
    def embedder(self):
        if self._embedder is None:
            from rvlab.library.embeddings import get_embedder

            self._embedder = get_embedder()
        return self._embedder

    def preload(self) -> threading.Thread:
        """Open the index and load the embedding model in a background thread, so that an interface's first
        search does not stall it for the seconds torch takes to import. A failure is kept in
        `preload_error`; the next search raises it again with the same message."""

        def target() -> None:
            try:
                self.index
                self.embedder.load()
            except BaseException as exc:  # noqa: BLE001 - reported through preload_error
                self.preload_error = exc

        self.preload_error: BaseException | None = None
        thread = threading.Thread(target=target, name="rvlab-library-preload", daemon=True)
        thread.start()
        return thread

    def index_config(self) -> IndexConfig:
        """Local mode: `<library>/index`. A server: the named collection (shared by every library naming it),
        else one of this library's own (its id), as before collections could be named."""
        if self.qdrant_url:
            collection = self.qdrant_collection or f"{COLLECTION}_{self.library_id[:12] or 'default'}"
            return IndexConfig(url=self.qdrant_url, api_key=self.qdrant_api_key, collection=collection)
        return IndexConfig(path=self.root / layout.INDEX_DIR)

    # -- a library shared through a Qdrant server (rvlab/library/shared.py) -----------------------------

    def _shared(self) -> Any:
        from rvlab.library.shared import SharedLibrary

        return SharedLibrary(self, self.index)

    def _ensure_shared(self) -> None:
        """Server mode, once per object: sync the cache with the server before the files are first read.
        An unreachable server is noted and the cache is used as it is."""
        if not self.qdrant_url or self._shared_tried or self._index is not None:
            return
        self._shared_tried = True
        try:
            self.index  # opening it syncs
        except LibraryError as exc:
            self._note(f"the shared library could not be synced ({exc}); using the local cache at {self.root}")

    def _pull(self, names: list[str]) -> None:
        """Server mode: take these names' versions from the server now (best effort, noted on failure)."""
        try:
            self._shared().sync(names)
        except LibraryError as exc:
            self._note(f"could not fetch {', '.join(names)} from the shared library: {exc}")

    @property
    def index(self) -> SkillIndex:
        """The open index; the first open of an empty one builds it from the files."""
        with self._lock:
            if self._index is None:
                idx, opened = acquire_index(self.index_config(), self.root)
                self._index = idx
                self._shared_tried = True
                if opened and (self.qdrant_url or idx.created or idx.count() == 0):
                    try:
                        if self.qdrant_url:
                            self._shared().sync()
                        else:
                            self._build(self.list())
                    except BaseException:
                        self._index = None
                        release_index(idx)
                        raise
            return self._index

    def hold(self, wait_s: float = 0.0, notify: Callable[[str], None] | None = None, *,
             poll_s: float = 0.5, sleep: Callable[[float], None] = time.sleep) -> "SkillLibrary":
        """Open the index now and keep it (with its lock, in local mode) until `close()`; returns self.

        A run calls this before its first task: the embedded index admits one process at a time, and a run
        that found it locked only when storing its first verified skill would have learned for nothing. If
        another process holds it, wait up to `wait_s` seconds (saying so once through `notify`), then raise
        LibraryLocked naming the setting. A Qdrant server has no such lock: this returns at once."""
        deadline = time.monotonic() + max(0.0, wait_s)
        told = False
        while True:
            try:
                self.index
                return self
            except LibraryLocked as exc:
                left = deadline - time.monotonic()
                if left <= 0:
                    waited = f" (waited {wait_s:g} s)" if wait_s > 0 else ""
                    raise LibraryLocked(f"{str(exc).rstrip('. ')}{waited}; to wait for it instead, set "
                                        "library.lock_wait_s (e.g. RVLAB_LIBRARY__LOCK_WAIT_S=600)") from None
                if not told and notify is not None:
                    notify(f"waiting up to {wait_s:g} s for the skill library at {self.root}: another rvlab "
                           "process is using it (library.lock_wait_s)")
                    told = True
                sleep(min(poll_s, left))

    def open_index(self, *, repair: bool = False) -> SkillIndex:
        """Open the index; with `repair`, a local index that cannot be opened is moved aside and rebuilt."""
        try:
            return self.index
        except LibraryLocked:
            raise
        except IndexUnavailable:
            if not repair or self.qdrant_url:
                raise
            path = self.root / layout.INDEX_DIR
            if path.exists():
                moved = layout.move_aside(self.root, path, layout.QUARANTINE_DIR, layout.stamp())
                self._note(f"the damaged index was moved to {moved}")
            return self.index

    @staticmethod
    def entry_for(record: SkillRecord) -> IndexEntry:
        return IndexEntry(name=record.name, version=record.version, description=record.description,
                          tags=tuple(record.tags), sha256=record.sha256)

    def _build(self, records: list[SkillRecord], progress: Progress | None = None, batch: int = 64) -> None:
        assert self._index is not None
        total = len(records)
        for start in range(0, total, batch):
            chunk = records[start:start + batch]
            vectors = self.embedder.embed([r.description for r in chunk])
            self._index.upsert([self.entry_for(r) for r in chunk], vectors)
            if progress:
                progress(min(start + batch, total), total)

    def sync_index(self, names: Iterable[str]) -> None:
        """Make the index agree with the files for these names (one point each, or none)."""
        names = list(names)
        index = self.index  # a fresh index builds itself from the files, which already include `names`
        if self.qdrant_url:
            self._shared().sync(names)
            return
        upserts: list[SkillRecord] = []
        deletes: list[str] = []
        for name in names:
            record = resolve(self.records(name))
            (upserts.append(record) if record is not None else deletes.append(name))
        if upserts:
            vectors = self.embedder.embed([r.description for r in upserts])
            index.upsert([self.entry_for(r) for r in upserts], vectors)
        index.delete(deletes)

    def reindex(self, progress: Progress | None = None) -> int:
        """Rebuild the index from the files (a damaged local index is moved aside first). Returns points."""
        with self._lock:
            index = self.open_index(repair=True)
            if self.qdrant_url:  # the server's collection is the shared library: never cleared, only rewritten
                self._shared().sync(refresh=True)
                return len(self.list())
            records = self.list()
            index.clear()
            self._build(records, progress)
            return len(records)

    def search(self, query: str, k: int | None = None, tags: Iterable[str] | None = None) -> list[SearchHit]:
        """Skills whose descriptions are nearest to `query`, best first, at most `k` (default: top_k).

        Hits the files no longer back (index drift) are skipped and noted rather than returned.
        """
        k = self.default_k if k is None else k
        if k <= 0 or not query.strip():
            return []
        tag_list = [tags] if isinstance(tags, str) else [t for t in (tags or []) if t]
        index = self.index  # opened (and lock taken) before the model loads: a locked library fails fast
        vector = self.embedder.embed_one(query)
        hits: list[SearchHit] = []
        if self.qdrant_url:
            return self._search_shared(index.search(vector, 4 * k + 8, tag_list or None), k)
        for entry, score in index.search(vector, k + 4, tag_list or None):
            if not layout.code_path(self.root, entry.name, entry.version).is_file():
                self._note(f"index out of sync: {entry.name}@{entry.version} is indexed but not stored; "
                           "run `rvlab skills doctor`")
                continue
            try:
                self.load(entry.name, entry.version)  # a damaged version is not returned (load notes why)
            except LibraryError as exc:
                self._note(str(exc))
                continue
            hits.append(SearchHit(entry.name, entry.version, score, entry.description, list(entry.tags)))
            if len(hits) == k:
                break
        return hits

    def _search_shared(self, found: list[tuple[IndexEntry, float]], k: int) -> list[SearchHit]:
        """Server mode: the points are versions, several per name; each name once, at its best score, as the
        version the cache resolves it to (names stored elsewhere since the last sync are fetched first)."""
        hits: list[SearchHit] = []
        seen: set[str] = set()
        for entry, score in found:
            if entry.name in seen or not valid_name(entry.name) or not entry.description:
                continue  # (a tombstone of a removed version has no description: nothing to find it by)
            seen.add(entry.name)
            if entry.version not in self.versions(entry.name):
                self._pull([entry.name])
            record = resolve(self.records(entry.name))
            if record is None:
                continue
            hits.append(SearchHit(record.name, record.version, score, record.description, list(record.tags)))
            if len(hits) == k:
                break
        return hits
