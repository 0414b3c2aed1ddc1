"""Glue between the files and the vector index: opening it, keeping it in step, rebuilding it, searching.

Why a module of its own: the index is derived (rebuildable from the files), so everything that touches it
is here and nothing in the read path needs it. It is opened on first search or write (the embedded
index admits one process; `hold` takes it before a run's first task), built from the files when empty,
moved to `<library>/quarantine/` and rebuilt when damaged (`open_index(repair=True)`), and it serves only
hits the files still back. With a Qdrant server (`qdrant_url`) the server's collection is the library and
the directory its cache: opening syncs once, and `_shared` / `_pull` hand over to `shared.SharedLibrary`.

`IndexingMixin` is one part of `rvlab.library.store.SkillLibrary` (which holds the state it uses).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable

from rvlab.library import dirlayout
from rvlab.library.errors import IndexUnavailable, LibraryError, LibraryLocked
from rvlab.library.index import COLLECTION, IndexConfig, IndexEntry, SkillIndex, acquire_index, release_index
from rvlab.library.records import SearchHit, SkillRecord
from rvlab.library.refs import resolve
from rvlab.library.skillfile import valid_name

Progress = Callable[[int, int], None]
"""Called as progress(done, total) during long operations (reindex)."""


class IndexingMixin:
    """The index side of SkillLibrary; see the module docstring."""

    root: Path
    qdrant_url: str
    qdrant_api_key: str
    qdrant_collection: str
    default_k: int
    _embedder: Any
    _index: SkillIndex | None
    _lock: threading.RLock
    _shared_tried: bool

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
        return IndexConfig(path=self.root / dirlayout.INDEX_DIR)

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
            path = self.root / dirlayout.INDEX_DIR
            if path.exists():
                moved = dirlayout.move_aside(self.root, path, dirlayout.QUARANTINE_DIR, dirlayout.stamp())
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
            if not dirlayout.code_path(self.root, entry.name, entry.version).is_file():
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
