"""The robot's log lines, sandbox errors and loop notices as they happen."""

from __future__ import annotations

import time
from typing import Any

from rich.text import Text
from textual.widgets import RichLog


def clock() -> str:
    return time.strftime("%H:%M:%S ")


class RobotLog(RichLog):
    clock = staticmethod(clock)  # each line's time stamp (snapshot tests pin it)

    def __init__(self, **kw: Any) -> None:
        super().__init__(max_lines=2000, wrap=True, markup=False, highlight=False, min_width=20, **kw)
        self.lines_text: list[str] = []  # plain copy, for tests and the attempt viewer
        self.border_title = "log"

    def _add(self, text: str, style: str = "", prefix: str = "") -> None:
        self.lines_text.append(prefix + text)
        del self.lines_text[:-2000]
        stamp = Text(self.clock(), style="dim")
        self.write(stamp + Text(prefix + text, style=style))

    def robot(self, text: str) -> None:
        self._add(text)

    def info(self, text: str) -> None:
        self._add(text, "cyan", "· ")

    def warning(self, text: str) -> None:
        self._add(text, "yellow", "⚠ ")

    def error(self, text: str) -> None:
        self._add(text, "bold red", "✗ ")

    def success(self, text: str) -> None:
        self._add(text, "green", "✓ ")
