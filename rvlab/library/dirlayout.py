"""Where things live inside a library directory, and moving things aside without deleting them.

```
<library>/library.json            format, id (names the server collection), creation time
<library>/skills/<name>/v<N>.py   the code: the source of truth
<library>/skills/<name>/v<N>.json its sidecar record
<library>/index/                  embedded Qdrant (derived; rebuildable)
<library>/quarantine/<stamp>/...  what doctor could not read, moved aside, never deleted
<library>/trash/<stamp>/...       what `skills rm` removed, recoverable by hand
```
"""

from __future__ import annotations

import os
import re
import shutil
import time
from pathlib import Path

LIBRARY_FILE = "library.json"
SKILLS_DIR = "skills"
INDEX_DIR = "index"
QUARANTINE_DIR = "quarantine"
TRASH_DIR = "trash"
WRITE_LOCK = ".write-lock"

VERSION_FILE_RE = re.compile(r"^v([1-9][0-9]{0,8})\.(py|json)$")


def code_path(root: Path, name: str, version: int) -> Path:
    return root / SKILLS_DIR / name / f"v{version}.py"


def sidecar_path(root: Path, name: str, version: int) -> Path:
    return root / SKILLS_DIR / name / f"v{version}.json"


def stamp() -> str:
    """A sortable, unique-enough folder name for one quarantine or trash batch."""
    return time.strftime("%Y%m%d-%H%M%S") + f"-{os.getpid()}-{time.monotonic_ns() % 1_000_000:06d}"


def move_aside(root: Path, path: Path, area: str, batch: str) -> Path:
    """Move `path` (inside `root`) to `<root>/<area>/<batch>/<same relative path>`; returns the new path.

    A rename within one file system is atomic, so the file is always somewhere; a name clash in the batch
    gets a numeric suffix rather than overwriting. A symbolic link is moved itself: its last component is
    never resolved, so the link, not what it points to (maybe outside the library), is what moves.
    """
    rel = (path.parent.resolve() / path.name).relative_to(root.resolve())
    dest = root / area / batch / rel
    dest.parent.mkdir(parents=True, exist_ok=True)
    candidate, n = dest, 1
    while candidate.exists():
        candidate = dest.with_name(f"{dest.name}.{n}")
        n += 1
    try:
        os.replace(path, candidate)
    except OSError:
        shutil.move(str(path), str(candidate))
    return candidate
