"""The vector index over skill descriptions: Qdrant embedded (default) or a Qdrant server.

Local mode keeps it inside the library directory (portable, no server) as derived data: one point per skill
name, holding the version retrieval should return, so it can always be rebuilt from the files. With
`qdrant_url` the collection on the server is the shared library itself: one point per stored version, with
its code and sidecar (rvlab/library/shared.py), so many machines share it and a directory is its cache.

Local mode takes an exclusive file lock for the life of the client; a second process gets LibraryLocked
with the library's path instead of Qdrant's RuntimeError.
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

from rvlab.library.embeddings import DIMENSION, MODEL_NAME
from rvlab.library.errors import IndexUnavailable, LibraryError, LibraryLocked

COLLECTION = "rvlab_skills"
_POINT_NS = uuid.UUID("7b0c6c1e-2f7e-4f53-9a51-6f1d1c5a0e11")


def point_id(name: str) -> str:
    """Stable point id per skill name: re-indexing a name replaces its point instead of adding one."""
    return str(uuid.uuid5(_POINT_NS, name))


@dataclass(frozen=True)
class IndexConfig:
    """Where the index lives. `path` for embedded local mode, or `url` (+ `api_key`) for a server."""

    path: Path | None = None
    url: str = ""
    api_key: str = ""
    collection: str = COLLECTION

    @property
    def where(self) -> str:
        return self.url if self.url else str(self.path)


@dataclass(frozen=True)
class IndexEntry:
    """The payload of one point: the version retrieval returns for `name`, and what was embedded."""

    name: str
    version: int
    description: str
    tags: tuple[str, ...]
    sha256: str

    def payload(self) -> dict[str, Any]:
        return {"name": self.name, "version": self.version, "description": self.description,
                "tags": list(self.tags), "sha256": self.sha256, "model": MODEL_NAME}

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> "IndexEntry":
        return cls(
            name=str(payload.get("name", "")),
            version=int(payload.get("version", 0) or 0),
            description=str(payload.get("description", "")),
            tags=tuple(payload.get("tags") or ()),
            sha256=str(payload.get("sha256", "")),
        )


def local_lock_held(path: Path) -> bool:
    """True if some process (this one included) holds the embedded index's lock at `path`."""
    lock = path / ".lock"
    if not lock.exists():
        return False
    try:
        with open(lock, "r+") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                return True
            fcntl.flock(fh, fcntl.LOCK_UN)
    except OSError:
        return False
    return False


def server_client(config: IndexConfig) -> Any:
    """The client for a Qdrant server. One function so that a test can put qdrant-client's local mode in the
    server's place and still run every line of the server code path around it."""
    from qdrant_client import QdrantClient

    # No background version probe: it only warns later, on another thread; the first real call
    # (collection_exists) reports an unreachable or refusing server as a LibraryError instead.
    return QdrantClient(url=config.url, api_key=config.api_key or None, timeout=10, check_compatibility=False)


def _match(**fields: Any) -> Any:
    from qdrant_client import models

    return models.Filter(must=[models.FieldCondition(key=k, match=models.MatchValue(value=v))
                               for k, v in fields.items() if v is not None])


class SkillIndex:
    """A thin, thread-safe wrapper over one Qdrant collection; every failure becomes a LibraryError."""

    def __init__(self, config: IndexConfig, library_dir: Path) -> None:
        self.config = config
        self.library_dir = library_dir
        self._lock = threading.RLock()
        self._client = self._connect()
        self.created = self._ensure_collection()

    # -- connection ---------------------------------------------------------------------------------

    def _locked_message(self) -> str:
        return (
            f"the skill library at {self.library_dir} is in use by another rvlab process: its embedded "
            f"Qdrant index ({self.config.path}) allows one process at a time. Close the other rvlab (the lab "
            "or a running command) and retry, or share the library through a Qdrant server (--qdrant-url)."
        )

    def _connect(self):
        from qdrant_client import QdrantClient

        if self.config.url:
            try:
                return server_client(self.config)
            except Exception as exc:  # noqa: BLE001 - bad URL and friends
                raise IndexUnavailable(f"cannot use Qdrant server {self.config.url}: {exc}") from None
        path = self.config.path
        assert path is not None
        if local_lock_held(path):
            raise LibraryLocked(self._locked_message())
        try:
            return QdrantClient(path=str(path), force_disable_check_same_thread=True)
        except RuntimeError as exc:
            if "already accessed" in str(exc):
                raise LibraryLocked(self._locked_message()) from None
            raise IndexUnavailable(self._damaged(exc)) from None
        except Exception as exc:  # noqa: BLE001 - corrupt meta.json / sqlite: the index is rebuildable
            raise IndexUnavailable(self._damaged(exc)) from None

    def _damaged(self, exc: BaseException) -> str:
        return (f"the vector index at {self.config.where} cannot be opened ({type(exc).__name__}: {exc}); "
                "the skill files are intact: run `rvlab skills reindex` to rebuild it")

    @contextlib.contextmanager
    def _guard(self, what: str) -> Iterator[None]:
        with self._lock:
            try:
                yield
            except LibraryError:
                raise
            except Exception as exc:  # noqa: BLE001 - network, server and storage errors
                where = f"Qdrant server {self.config.url}" if self.config.url else f"index {self.config.path}"
                raise IndexUnavailable(f"{what} failed on {where}: {type(exc).__name__}: {exc}") from None

    def _ensure_collection(self) -> bool:
        """Create the collection if missing, or recreate it if its vectors do not fit the model."""
        from qdrant_client import models

        with self._guard("opening the collection"):
            name = self.config.collection
            if self._client.collection_exists(name):
                params = self._client.get_collection(name).config.params.vectors
                size = getattr(params, "size", None)
                distance = getattr(params, "distance", None)
                if size == DIMENSION and distance == models.Distance.COSINE:
                    return False
                self._client.delete_collection(name)
            self._client.create_collection(
                name, vectors_config=models.VectorParams(size=DIMENSION, distance=models.Distance.COSINE))
            if self.config.url:  # payload indexes only matter (and only exist) on a server
                for key in ("name", "tags"):
                    self._client.create_payload_index(name, key, field_schema=models.PayloadSchemaType.KEYWORD)
            return True

    def close(self) -> None:
        with self._lock:
            if self._client is not None:
                with contextlib.suppress(Exception):
                    self._client.close()
                self._client = None

    # -- data ---------------------------------------------------------------------------------------

    def count(self) -> int:
        with self._guard("counting points"):
            return int(self._client.count(self.config.collection, exact=True).count)

    def entries(self) -> dict[str, IndexEntry]:
        """Every point's payload by name (scrolls the whole collection; it holds one point per skill)."""
        out: dict[str, IndexEntry] = {}
        with self._guard("reading the index"):
            offset = None
            while True:
                points, offset = self._client.scroll(self.config.collection, limit=1024, offset=offset,
                                                     with_payload=True, with_vectors=False)
                for p in points:
                    entry = IndexEntry.from_payload(p.payload or {})
                    if entry.name:
                        out[entry.name] = entry
                if offset is None:
                    break
        return out

    def payloads(self, name: str | None = None) -> list[dict[str, Any]]:
        """Every point's payload (of one skill name, if given), in no particular order."""
        out: list[dict[str, Any]] = []
        with self._guard("reading the collection"):
            offset = None
            while True:
                points, offset = self._client.scroll(self.config.collection, limit=512, offset=offset,
                                                     scroll_filter=_match(name=name) if name else None,
                                                     with_payload=True, with_vectors=False)
                out += [dict(p.payload or {}) for p in points]
                if offset is None:
                    return out

    def put(self, points: Sequence[tuple[str, Sequence[float], dict[str, Any]]]) -> None:
        """Write points given as (id, vector, payload)."""
        from qdrant_client import models

        structs = [models.PointStruct(id=pid, vector=list(v), payload=pl) for pid, v, pl in points]
        with self._guard("writing to the collection"):
            for start in range(0, len(structs), 256):
                self._client.upsert(self.config.collection, points=structs[start:start + 256], wait=True)

    def set_payload(self, point: str, payload: dict[str, Any]) -> None:
        """Change some payload keys of one point, keeping its vector and the other keys."""
        with self._guard("updating the collection"):
            self._client.set_payload(self.config.collection, payload=payload, points=[point], wait=True)

    def delete_where(self, name: str, version: int | None = None, sha256: str | None = None) -> None:
        """Delete the points of a skill name (one version of it, one code of that version, if given)."""
        from qdrant_client import models

        with self._guard("deleting from the collection"):
            self._client.delete(self.config.collection, wait=True, points_selector=models.FilterSelector(
                filter=_match(name=name, version=version, sha256=sha256)))

    def delete_ids(self, ids: Sequence[str]) -> None:
        from qdrant_client import models

        if ids:
            with self._guard("deleting from the collection"):
                self._client.delete(self.config.collection, wait=True,
                                    points_selector=models.PointIdsList(points=list(ids)))

    def upsert(self, entries: Sequence[IndexEntry], vectors: Sequence[Sequence[float]]) -> None:
        from qdrant_client import models

        if not entries:
            return
        points = [models.PointStruct(id=point_id(e.name), vector=list(v), payload=e.payload())
                  for e, v in zip(entries, vectors, strict=True)]
        with self._guard("writing to the index"):
            for start in range(0, len(points), 512):
                self._client.upsert(self.config.collection, points=points[start:start + 512], wait=True)

    def delete(self, names: Sequence[str]) -> None:
        from qdrant_client import models

        if not names:
            return
        with self._guard("deleting from the index"):
            self._client.delete(self.config.collection,
                                points_selector=models.PointIdsList(points=[point_id(n) for n in names]),
                                wait=True)

    def clear(self) -> None:
        """Drop and recreate the collection (reindex starts from nothing)."""
        with self._guard("clearing the index"):
            self._client.delete_collection(self.config.collection)
        self._ensure_collection()

    def search(self, vector: Sequence[float], k: int, tags: Sequence[str] | None = None
               ) -> list[tuple[IndexEntry, float]]:
        """Nearest points, best first; with `tags`, only points carrying every one of them."""
        from qdrant_client import models

        query_filter = None
        if tags:
            query_filter = models.Filter(must=[
                models.FieldCondition(key="tags", match=models.MatchValue(value=t)) for t in tags])
        with self._guard("searching the index"):
            points = self._client.query_points(self.config.collection, query=list(vector), limit=max(1, k),
                                               query_filter=query_filter, with_payload=True).points
        return [(IndexEntry.from_payload(p.payload or {}), float(p.score)) for p in points]


# -- one embedded index per path per process -------------------------------------------------------------

_open_local: dict[Path, list] = {}  # resolved path -> [SkillIndex, handles]
_open_lock = threading.Lock()


def acquire_index(config: IndexConfig, library_dir: Path) -> tuple[SkillIndex, bool]:
    """Open the index, sharing one embedded client per path within this process.

    Qdrant's local lock is per open file, so two SkillLibrary objects for the same directory in one process
    (say the lab and its loop) would lock each other out; they share one client instead. Returns the index
    and whether this call opened it (the caller builds a fresh index only then).
    """
    if config.url or config.path is None:
        return SkillIndex(config, library_dir), True
    key = Path(config.path).resolve()
    with _open_lock:
        entry = _open_local.get(key)
        if entry is not None and entry[0]._client is not None:
            entry[1] += 1
            return entry[0], False
        index = SkillIndex(config, library_dir)
        _open_local[key] = [index, 1]
        return index, True


@atexit.register
def _close_open_indexes() -> None:
    """Close every embedded index still open when the interpreter exits, before it tears modules down.

    Why: otherwise the Qdrant client closes from its `__del__` during finalization, where its close imports
    `portalocker`; if the embedder's daemon thread is mid-import then (a library held with `warm`, a
    process exiting within seconds), that import waits on a module lock the frozen thread keeps and the
    process never exits (1 exit in 3 hung, measured)."""
    with _open_lock:
        entries = list(_open_local.values())
        _open_local.clear()
    for index, _handles in entries:
        index.close()


def release_index(index: SkillIndex) -> None:
    """Give back a handle from acquire_index; the client closes (and unlocks) with the last one."""
    if index.config.url or index.config.path is None:
        index.close()
        return
    key = Path(index.config.path).resolve()
    with _open_lock:
        entry = _open_local.get(key)
        if entry is None or entry[0] is not index:
            index.close()
            return
        entry[1] -= 1
        if entry[1] <= 0:
            del _open_local[key]
            index.close()
