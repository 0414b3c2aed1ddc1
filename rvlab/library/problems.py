"""The damage a library noticed while serving it (damaged sidecars, stale index hits, a failed sync).

Why an object of its own: the reader, the writer and the index each notice problems, and `doctor` and the
CLI read them from one list (`SkillLibrary.problems`); handing the same `ProblemLog` to every part keeps
that one list without any part reaching into another.
"""

from __future__ import annotations

import threading


class ProblemLog(list[str]):
    """A list of problem lines (a plain list to its readers), each noted once, safely from any thread."""

    def __init__(self) -> None:
        super().__init__()
        self._lock = threading.Lock()

    def note(self, problem: str) -> None:
        with self._lock:
            if problem not in self:
                self.append(problem)
