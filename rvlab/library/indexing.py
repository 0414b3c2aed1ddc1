"""The library's vector index as a part it holds: opening it, keeping it in step, rebuilding it, searching.

Why an object of its own: the index is derived (rebuildable from the files), so everything that touches it
is here and nothing in the read path needs it. `LibraryIndex` is handed what it uses (the directory, the
reader it builds from, the problem log, the library's lock, where the index lives, the embedder) and the
library holds one. The index is opened on first search or write (the embedded index admits one process;
`hold` takes it before a run's first task), built from the files when empty, moved to
`<library>/quarantine/` and rebuilt when damaged (`open_index(repair=True)`), and it serves only hits the
files still back. With a Qdrant server (`qdrant_url`) the server's collection is the library and the
directory its cache: opening syncs once, and `shared()` / `pull` hand over to `shared.SharedLibrary`.

The embedding model is off the critical path: `warm()` loads it in a background thread (a run starts it
when it holds the library), and only what needs the vectors (a search, an index write) waits for it; a
model that cannot load raises its one-line error there, as a load in the foreground would.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

from rvlab.library import dirlayout
from rvlab.library.errors import IndexUnavailable, LibraryError, LibraryLocked
from rvlab.library.index import COLLECTION, IndexConfig, IndexEntry, SkillIndex, acquire_index, release_index
from rvlab.library.problems import ProblemLog
from rvlab.library.reading import SkillReader
from rvlab.library.records import SearchHit, SkillRecord
from rvlab.library.refs import resolve
from rvlab.library.skillfile import valid_name

Progress = Callable[[int, int], None]
"""Called as progress(done, total) during long operations (reindex)."""


@dataclass(frozen=True)
class IndexPlace:
    """Where a library's index lives: local (`<library>/index`) unless a Qdrant server is named."""

    qdrant_url: str = ""
    qdrant_api_key: str = ""
    qdrant_collection: str = ""


class LibraryIndex:
    """The index side of a library; see the module docstring.

    `holder` is what a server-shared library syncs through (`shared.HoldingLibrary`: the library's reads,
    its write lock and sidecar writes); `library_id` names a server collection of the library's own."""

    def __init__(self, root: Path, reader: SkillReader, problems: ProblemLog, lock: threading.RLock,
                 place: IndexPlace, library_id: Callable[[], str], holder: Any, embedder: Any = None) -> None:
        self.root = root
        self.reader = reader
        self.problems = problems
        self.place = place
        self.library_id = library_id
        self.holder = holder
        self._lock = lock
        self._embedder = embedder
        self._index: SkillIndex | None = None
        self._shared_tried = True  # server mode: `ensure_synced` does nothing until the library has opened
        self.preload_error: BaseException | None = None

    @property
    def is_shared(self) -> bool:
        return bool(self.place.qdrant_url)

    @property
    def is_open(self) -> bool:
        return self._index is not None

    # -- the embedding model ----------------------------------------------------------------------------

    @property
    def embedder(self) -> Any:
        """The embedder (the process-wide one unless one was given); not loaded until something embeds."""
        if self._embedder is None:
            from rvlab.library.embeddings import get_embedder

            self._embedder = get_embedder()
        return self._embedder

    @property
    def vectors_ready(self) -> bool:
        """True once the model is loaded: a search or index write will not wait for it."""
        return bool(getattr(self.embedder, "loaded", True))

    def warm(self) -> threading.Thread | None:
        """Load the embedding model in a background thread (once per embedder) and return that thread.

        Why not in the foreground: torch and the model take seconds, and most of a run's start (the world,
        the sandbox's workers, the first task when its skill is found by name or by the solver) needs no
        vectors. The embedder's own lock makes a search that comes first wait for this load, not start a
        second one; a failed load is the embedder's `load_error`, raised again by the next embed that needs it."""
        preload = getattr(self.embedder, "preload", None)
        if preload is None or self.vectors_ready:
            return None
        return preload()

    def preload(self) -> threading.Thread:
        """Open the index and load the model in a background thread, so that an interface's first search does
        not stall it. A failure is kept in `preload_error`; the next search raises it again."""

        def target() -> None:
            try:
                self.index
                self.embedder.load()
            except BaseException as exc:  # noqa: BLE001 - reported through preload_error
                self.preload_error = exc

        self.preload_error = None
        thread = threading.Thread(target=target, name="rvlab-library-preload", daemon=True)
        thread.start()
        return thread

    # -- a library shared through a Qdrant server (rvlab/library/shared.py) -----------------------------

    def config(self) -> IndexConfig:
        """Local mode: `<library>/index`. A server: the named collection (shared by every library naming it),
        else one of this library's own (its id), as before collections could be named."""
        if self.is_shared:
            library_id = self.library_id()
            collection = self.place.qdrant_collection or f"{COLLECTION}_{library_id[:12] or 'default'}"
            return IndexConfig(url=self.place.qdrant_url, api_key=self.place.qdrant_api_key, collection=collection)
        return IndexConfig(path=self.root / dirlayout.INDEX_DIR)

    def shared(self) -> Any:
        from rvlab.library.shared import SharedLibrary

        return SharedLibrary(self.holder, self.index)

    def opened(self) -> None:
        """The library finished opening: from now on the first read of the files syncs the cache once."""
        self._shared_tried = False

    def ensure_synced(self) -> None:
        """Server mode, once per library: sync the cache with the server before the files are first read.
        An unreachable server is noted and the cache is used as it is."""
        if not self.is_shared or self._shared_tried or self._index is not None:
            return
        self._shared_tried = True
        try:
            self.index  # opening it syncs
        except LibraryError as exc:
            self.problems.note(f"the shared library could not be synced ({exc}); using the local cache at "
                               f"{self.root}")

    def pull(self, names: list[str]) -> None:
        """Server mode: take these names' versions from the server now (best effort, noted on failure)."""
        try:
            self.shared().sync(names)
        except LibraryError as exc:
            self.problems.note(f"could not fetch {', '.join(names)} from the shared library: {exc}")

    # -- opening ---------------------------------------------------------------------------------------

    @property
    def index(self) -> SkillIndex:
        """The open index; the first open of an empty one builds it from the files."""
        with self._lock:
            if self._index is None:
                idx, opened = acquire_index(self.config(), self.root)
                self._index = idx
                self._shared_tried = True
                if opened and (self.is_shared or idx.created or idx.count() == 0):
                    try:
                        if self.is_shared:
                            self.shared().sync()
                        else:
                            self._build(self.reader.list())
                    except BaseException:
                        self._index = None
                        release_index(idx)
                        raise
            return self._index

    def hold(self, wait_s: float = 0.0, notify: Callable[[str], None] | None = None, *,
             poll_s: float = 0.5, sleep: Callable[[float], None] = time.sleep, warm: bool = True) -> None:
        """Open the index now and keep it (with its lock, in local mode) until `close()`.

        A run calls this before its first task: the embedded index admits one process at a time, and a run
        that found it locked only when storing its first verified skill would have learned for nothing. If
        another process holds it, wait up to `wait_s` seconds (saying so once through `notify`), then raise
        LibraryLocked naming the setting. A Qdrant server has no such lock: this returns at once. Once held,
        the embedding model starts loading in the background (`warm`), unless `warm` is False: a run whose
        first task may need no search (direct reuse) loads it only when a search asks for it."""
        deadline = time.monotonic() + max(0.0, wait_s)
        told = False
        while True:
            try:
                self.index
                if warm:
                    self.warm()
                return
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
            if not repair or self.is_shared:
                raise
            path = self.root / dirlayout.INDEX_DIR
            if path.exists():
                moved = dirlayout.move_aside(self.root, path, dirlayout.QUARANTINE_DIR, dirlayout.stamp())
                self.problems.note(f"the damaged index was moved to {moved}")
            return self.index

    def close(self) -> None:
        """Release the index (and its lock in local mode); it reopens on demand."""
        with self._lock:
            if self._index is not None:
                release_index(self._index)
                self._index = None

    # -- keeping it in step with the files ---------------------------------------------------------------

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

    def sync(self, names: Iterable[str]) -> None:
        """Make the index agree with the files for these names (one point each, or none)."""
        names = list(names)
        index = self.index  # a fresh index builds itself from the files, which already include `names`
        if self.is_shared:
            self.shared().sync(names)
            return
        upserts: list[SkillRecord] = []
        deletes: list[str] = []
        for name in names:
            record = resolve(self.reader.records(name))
            (upserts.append(record) if record is not None else deletes.append(name))
        if upserts:
            vectors = self.embedder.embed([r.description for r in upserts])
            index.upsert([self.entry_for(r) for r in upserts], vectors)
        index.delete(deletes)

    def reindex(self, progress: Progress | None = None) -> int:
        """Rebuild the index from the files (a damaged local index is moved aside first). Returns points."""
        with self._lock:
            index = self.open_index(repair=True)
            if self.is_shared:  # the server's collection is the shared library: never cleared, only rewritten
                self.shared().sync(refresh=True)
                return len(self.reader.list())
            records = self.reader.list()
            index.clear()
            self._build(records, progress)
            return len(records)

    # -- searching -------------------------------------------------------------------------------------

    def search(self, query: str, k: int, tags: Iterable[str] | None = None) -> list[SearchHit]:
        """Skills whose descriptions are nearest to `query`, best first, at most `k`.

        Hits the files no longer back (index drift) are skipped and noted rather than returned.
        """
        if k <= 0 or not query.strip():
            return []
        tag_list = [tags] if isinstance(tags, str) else [t for t in (tags or []) if t]
        index = self.index  # opened (and lock taken) before the model loads: a locked library fails fast
        vector = self.embedder.embed_one(query)  # waits for a load under way in the background (`warm`)
        hits: list[SearchHit] = []
        if self.is_shared:
            return self._search_shared(index.search(vector, 4 * k + 8, tag_list or None), k)
        for entry, score in index.search(vector, k + 4, tag_list or None):
            if not dirlayout.code_path(self.root, entry.name, entry.version).is_file():
                self.problems.note(f"index out of sync: {entry.name}@{entry.version} is indexed but not stored; "
                                   "run `rvlab skills doctor`")
                continue
            try:
                self.reader.load(entry.name, entry.version)  # a damaged version is not returned (load notes why)
            except LibraryError as exc:
                self.problems.note(str(exc))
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
            if entry.version not in self.reader.versions(entry.name):
                self.pull([entry.name])
            record = resolve(self.reader.records(entry.name))
            if record is None:
                continue
            hits.append(SearchHit(record.name, record.version, score, record.description, list(record.tags)))
            if len(hits) == k:
                break
        return hits
