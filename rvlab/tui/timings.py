"""How long slow things took last time in this home (the lab's estimates), in `<home>/lab-timings.json`.

Loading the embedding model takes 12.5 s on a loaded machine; the lab's status line counts the seconds, and
with the last load's time it can say how long it will be. A missing or damaged file is no estimate, never an
error. Nothing here imports textual.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

TIMINGS_FILE = "lab-timings.json"
EMBEDDING_LOAD = "embedding_model_load_s"


def read_timing(home: Path, key: str) -> float | None:
    try:
        value = json.loads((home / TIMINGS_FILE).read_text(encoding="utf-8")).get(key)
    except (OSError, ValueError, AttributeError):
        return None
    return float(value) if isinstance(value, (int, float)) and value > 0 else None


def write_timing(home: Path, key: str, seconds: float) -> None:
    """Keep `seconds` for `key` (atomically; a failure to write only loses the next estimate)."""
    path = home / TIMINGS_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        data = data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        data = {}
    data[key] = round(seconds, 1)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        home.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)


def loading_note(what: str, elapsed_s: float, last_s: float | None) -> str:
    """`loading embedding model… 4 s of about 12 s` (the last load's time), or without the estimate."""
    note = f"loading {what}… {elapsed_s:.0f} s"
    if last_s is not None:
        note += f" of about {last_s:.0f} s"
    return note
