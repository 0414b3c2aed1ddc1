"""Recordings with some exchanges left out, for replays of sessions in which the code since asks the model less
(a phrase rule reads a request the model was asked about, direct reuse does a task the planner wrote): the
other prompts, and so the replay of each, are unchanged."""

from __future__ import annotations

import json
from pathlib import Path


def _asks_about(line: str, descriptions: list[str]) -> bool:
    return any(d in json.loads(line)["messages"][-1]["content"] for d in descriptions)


def without_exchanges_for(recording: Path, descriptions: list[str], out: Path) -> Path:
    """A copy of `recording` at `out` without the exchanges whose last message asked about `descriptions`."""
    header, *lines = recording.read_text(encoding="utf-8").splitlines(keepends=True)
    out.write_text(header + "".join(line for line in lines if not _asks_about(line, descriptions)), encoding="utf-8")
    return out

