"""The skill library: versioned skill files with sidecars (the truth) plus a rebuildable vector index.

`SkillLibrary` is what the loop, the lab and the CLI use, and it is the sandbox's `SkillSource`
(`names()`, `source(name)`). Reading needs only the files, so `skills list` works while another process
holds the embedded index; the index (and the embedding model) are opened on first search or write.

Which version a bare name means: the newest whose last verification passed; failing that the newest never
verified (e.g. just seeded); failing that the newest. `name@N` pins a version.

This module opens (or creates and seeds) a library directory and assembles `SkillLibrary` from one part
per concern, each in its own module: `reading` (files -> records and verified code), `writing` (new
versions, sidecar updates, removal; locked, atomic, never overwriting), `indexing` (the vector index and
the shared-library glue; search) and `refs` (what `name` / `name@N` mean). The names other packages import
from here (`SkillLibrary`, `parse_ref`, `resolve`, `default_seed_dir`, `Progress`, `LIBRARY_FORMAT`, and
the library's errors and records) stay importable from this module.
"""

from __future__ import annotations

import json
import os
import threading
import time
import uuid
from pathlib import Path
from typing import Any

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
from rvlab.library.index import SkillIndex, release_index
from rvlab.library.indexing import IndexingMixin, Progress
from rvlab.library.reading import ReadingMixin
from rvlab.library.records import Provenance, SearchHit, SkillRecord, Verification
from rvlab.library.refs import parse_ref, resolve
from rvlab.library.writing import WritingMixin, _as_provenance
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


class SkillLibrary(ReadingMixin, WritingMixin, IndexingMixin):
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
            atomic_write_text(self.root / dirlayout.LIBRARY_FILE, json.dumps(self.manifest, indent=2) + "\n")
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
