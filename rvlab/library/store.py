"""The skill library: versioned skill files with sidecars (the truth) plus a rebuildable vector index.

`SkillLibrary` is what the loop, the lab and the CLI use, and it is the sandbox's `SkillSource`
(`names()`, `source(name)`). Reading needs only the files, so `skills list` works while another process
holds the embedded index; the index (and the embedding model) are opened on first search or write.

Which version a bare name means: the newest whose last verification passed; failing that the newest never
verified (e.g. just seeded); failing that the newest. `name@N` pins a version.

This module opens (or creates and seeds) a library directory and holds one collaborator per concern, each
in its own module and each handed what it uses: `reader` (`reading.SkillReader`: files -> records and
verified code), `vector_index` (`indexing.LibraryIndex`: the vector index, the embedding model and the
shared-library glue; search; `index` stays the open Qdrant index) and `writer` (`writing.SkillWriter`: new
versions, sidecar updates, removal; locked, atomic, never overwriting). They share only what they are
given: the directory, one `ProblemLog` and one lock. `SkillLibrary`'s methods are the library's one public
face and each delegates to one part, so a call can be followed past the library to the part that does it. The names other packages import from
here (`SkillLibrary`, `parse_ref`, `resolve`, `default_seed_dir`, `Progress`, `LIBRARY_FORMAT`, and the
library's errors and records) stay importable from this module.
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Iterable

from rvlab.library import dirlayout
from rvlab.library.atomic import atomic_write_text
from rvlab.library.errors import (
    IndexUnavailable,
    LibraryError,
    LibraryLocked,
    LibraryUnreadable,
    SidecarError,
    SkillDamaged,
    SkillNotFound,
)
from rvlab.library.index import IndexConfig, IndexEntry, SkillIndex
from rvlab.library.indexing import IndexPlace, LibraryIndex, Progress
from rvlab.library.problems import ProblemLog
from rvlab.library.reading import SkillReader
from rvlab.library.records import Provenance, SearchHit, SkillRecord, Verification
from rvlab.library.refs import parse_ref, resolve
from rvlab.library.writing import SkillWriter, _as_provenance
from rvlab.sandbox.sources import seed_skills_dir

__all__ = [
    "LIBRARY_FORMAT", "Progress", "SkillLibrary", "default_seed_dir", "parse_ref", "resolve", "_as_provenance",
    "IndexUnavailable", "LibraryError", "LibraryLocked", "LibraryUnreadable", "SidecarError", "SkillDamaged",
    "SkillNotFound", "Provenance", "SearchHit", "SkillRecord", "Verification",
]

LIBRARY_FORMAT = 1


def default_seed_dir() -> Path:
    """The repository's seed skills: the sandbox's `seed_skills_dir`, the one place that names them."""
    return seed_skills_dir()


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
        self.default_k = default_k
        self._lock = threading.RLock()
        self.problems = ProblemLog()
        """Damage noticed while reading (damaged sidecars, stale index hits); `doctor` repairs them."""
        self.manifest: dict[str, Any] = {}
        self.reader = SkillReader(self.root, self.problems)
        self.vector_index = LibraryIndex(self.root, self.reader, self.problems, self._lock,
                                  IndexPlace(qdrant_url, qdrant_api_key, qdrant_collection),
                                  lambda: self.library_id, holder=self, embedder=embedder)
        self.writer = SkillWriter(self.root, self.reader, self.problems, self._lock, self.vector_index)
        if qdrant_url:
            self.reader.remote = self.vector_index  # the directory is the server's cache: reads sync it first
        self.created = self._open(seed_dir)
        self.vector_index.opened()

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
        if entries and dirlayout.LIBRARY_FILE not in entries and dirlayout.SKILLS_DIR not in entries:
            raise LibraryUnreadable(
                f"{root} is not an rvlab skill library (no {dirlayout.LIBRARY_FILE} or {dirlayout.SKILLS_DIR}/) and is "
                "not empty; point --library at an existing library or a new or empty directory")
        created = not entries
        try:
            self.skills_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LibraryUnreadable(f"cannot create the library directory {root}: {exc.strerror or exc}") from None
        manifest_path = root / dirlayout.LIBRARY_FILE
        if manifest_path.exists():
            try:
                self.manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
                if not isinstance(self.manifest, dict):
                    raise ValueError("not an object")
            except PermissionError:
                raise LibraryUnreadable(f"cannot read {manifest_path}: permission denied") from None
            except (ValueError, OSError) as exc:
                self.manifest = {}
                self.problems.note(f"{manifest_path}: damaged ({exc}); `rvlab skills doctor` rewrites it")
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
            atomic_write_text(self.root / dirlayout.LIBRARY_FILE, json.dumps(self.manifest, indent=2) + "\n")
        except OSError as exc:
            raise LibraryUnreadable(f"cannot write to the library directory {self.root}: "
                                    f"{exc.strerror or exc}") from None

    def close(self) -> None:
        """Release the index (and its lock in local mode). The library stays usable; it reopens on demand."""
        self.vector_index.close()

    def __enter__(self) -> "SkillLibrary":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading (reading.SkillReader) ---------------------------------------------------------------

    @property
    def skills_dir(self) -> Path:
        return self.reader.skills_dir

    def names(self) -> list[str]:
        """Skill names with at least one stored version (the sandbox's SkillSource)."""
        return self.reader.names()

    def versions(self, name: str) -> list[int]:
        return self.reader.versions(name)

    def read_source(self, name: str, version: int) -> str:
        return self.reader.read_source(name, version)

    def verified_source(self, record: SkillRecord) -> str:
        return self.reader.verified_source(record)

    def read_sidecar(self, name: str, version: int) -> SkillRecord:
        return self.reader.read_sidecar(name, version)

    def load(self, name: str, version: int) -> SkillRecord:
        return self.reader.load(name, version)

    def records(self, name: str) -> list[SkillRecord]:
        return self.reader.records(name)

    def get(self, ref: str, version: int | None = None) -> SkillRecord:
        return self.reader.get(ref, version)

    def source(self, ref: str) -> str | None:
        """The code `ref` resolves to, or None (the sandbox's SkillSource)."""
        return self.reader.source(ref)

    def list(self) -> list[SkillRecord]:
        return self.reader.list()

    def damaged(self) -> list[str]:
        return self.reader.damaged()

    def all_records(self) -> list[SkillRecord]:
        return self.reader.all_records()

    def note(self, problem: str) -> None:
        self.problems.note(problem)


    def __len__(self) -> int:
        return len(self.reader)

    def __contains__(self, ref: object) -> bool:
        return ref in self.reader

    # -- writing (writing.SkillWriter) ---------------------------------------------------------------

    def write_lock(self) -> contextlib.AbstractContextManager[None]:
        return self.writer.write_lock()

    def add(self, source: str, provenance: Provenance | dict[str, Any] | None = None, **kwargs: Any) -> SkillRecord:
        """Store `source` as the next version of its skill (see `SkillWriter.add` for the options)."""
        return self.writer.add(source, provenance, **kwargs)

    def remove(self, ref: str, *, index: bool = True) -> list[SkillRecord]:
        return self.writer.remove(ref, index=index)

    def record_use(self, ref: str, ok: bool, version: int | None = None) -> SkillRecord | None:
        return self.writer.record_use(ref, ok, version)

    def record_verification(self, name: str, version: int, verification: Verification, *,
                            index: bool = True) -> SkillRecord:
        return self.writer.record_verification(name, version, verification, index=index)

    def write_record(self, record: SkillRecord) -> None:
        """Overwrite a version's sidecar (doctor's repairs); the code file must exist."""
        self.writer.write_record(record)

    def write_sidecar(self, record: SkillRecord) -> None:
        """Write a sidecar (a damaged one in the way is quarantined): the shared library's cache writes."""
        self.writer.write_sidecar(record)

    # -- the index (indexing.LibraryIndex) -----------------------------------------------------------

    @property
    def index(self) -> SkillIndex:
        """The open index; the first open of an empty one builds it from the files."""
        return self.vector_index.index

    @property
    def embedder(self) -> Any:
        return self.vector_index.embedder

    @property
    def vectors_ready(self) -> bool:
        """True once the embedding model is loaded: a search or an index write will not wait for it."""
        return self.vector_index.vectors_ready

    def preload(self) -> threading.Thread:
        return self.vector_index.preload()

    @property
    def preload_error(self) -> BaseException | None:
        return self.vector_index.preload_error

    def index_config(self) -> IndexConfig:
        return self.vector_index.config()

    def hold(self, wait_s: float = 0.0, notify: Callable[[str], None] | None = None, *,
             poll_s: float = 0.5, sleep: Callable[[float], None] = time.sleep, warm: bool = True) -> "SkillLibrary":
        """Open the index now and keep it until `close()` (see `LibraryIndex.hold`); returns self."""
        self.vector_index.hold(wait_s, notify, poll_s=poll_s, sleep=sleep, warm=warm)
        return self

    def open_index(self, *, repair: bool = False) -> SkillIndex:
        return self.vector_index.open_index(repair=repair)

    @staticmethod
    def entry_for(record: SkillRecord) -> IndexEntry:
        return LibraryIndex.entry_for(record)

    def sync_index(self, names: Iterable[str]) -> None:
        """Make the index agree with the files for these names."""
        self.vector_index.sync(names)

    def reindex(self, progress: Progress | None = None) -> int:
        return self.vector_index.reindex(progress)

    def search(self, query: str, k: int | None = None, tags: Iterable[str] | None = None) -> list[SearchHit]:
        """Skills whose descriptions are nearest to `query`, best first, at most `k` (default: top_k)."""
        return self.vector_index.search(query, self.default_k if k is None else k, tags)
