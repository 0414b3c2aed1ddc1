"""Loading the embedding model behind the lab's first proposal, with the seconds shown in the status line.

Why a function of its own: it runs in a worker thread and touches the screen only through what it is
handed (`show(what, started, last_s)`, '' ending the note, and `warn(text)`), so the app's worker is one
line and the timing file (`rvlab.tui.timings`) is read and written in one place.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable


def load_embeddings(library: Any, home: Path, show: Callable[[str, float, float | None], None],
                    warn: Callable[[str], None]) -> None:
    """Load the library's embedding model now, while the person reads the first proposal; a model that does
    not load is a warning here and the search's own one-line error when a search needs it."""
    from rvlab.tui.timings import EMBEDDING_LOAD, read_timing, write_timing

    embedder = getattr(library, "embedder", None)
    if embedder is None or getattr(embedder, "loaded", True):
        return
    started = time.monotonic()
    show("embedding model", started, read_timing(home, EMBEDDING_LOAD))
    try:
        embedder.load()
    except Exception as exc:
        show("", 0.0, None)
        warn(f"the embedding model did not load ({exc}); skill search will fail until it does")
        return
    write_timing(home, EMBEDDING_LOAD, time.monotonic() - started)
    show("", 0.0, None)
