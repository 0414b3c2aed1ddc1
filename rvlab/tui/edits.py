"""Keeping a person's code edit that is about to be dropped: a copy in the run directory's `edits/` folder.

The README promises an edit is never replaced. When the person asks for something that does drop an edit
that has not run (regenerate, skip, cancel the run, a new run, quit), the lab asks first and keeps a copy
here, so a slip of a key costs nothing: the file is plain Python, `edits/<task>-<attempt>.py`, next to the
`attempts/` folders of the same run. Nothing here imports textual.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

EDITS_DIR = "edits"


def edits_folder(session: Any, fallback: Path) -> Path:
    """Where a session's dropped edits go: its run directory (`recorder.dir`), or `fallback` when the session
    records no run (or there is no session yet)."""
    recorder = getattr(session, "recorder", None)
    run_dir = getattr(recorder, "dir", None)
    return (Path(run_dir) if run_dir is not None else fallback) / EDITS_DIR


def keep_edit(folder: Path, task_id: int | None, attempt: int, code: str) -> Path:
    """Write `code` to a new file in `folder` and return its path. Never overwrites: a second edit of the same
    attempt gets `-2`, `-3`…; the write is atomic, so a crash leaves the old files and no half file."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{(task_id or 0):03d}-{attempt}"
    path = folder / f"{stem}.py"
    n = 1
    while path.exists():
        n += 1
        path = folder / f"{stem}-{n}.py"
    tmp = folder / f".{path.name}.{os.getpid()}.tmp"
    try:
        tmp.write_text(code, encoding="utf-8", errors="surrogateescape")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
