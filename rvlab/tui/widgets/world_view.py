"""The camera image of the simulated scene, drawn with half blocks (two pixel rows per terminal row)."""

from __future__ import annotations

from typing import Any

from rich.segment import Segment
from rich.style import Style
from textual.message import Message
from textual.strip import Strip
from textual.widget import Widget


class WorldView(Widget):
    """Shows strips made by `rvlab.tui.render.image_to_strips`; posts `Resized` when its size changes."""

    class Resized(Message):
        def __init__(self, width: int, rows: int) -> None:
            super().__init__()
            self.width = width
            self.rows = rows

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.strips: list[Strip] = []
        self.placeholder = "starting the simulator…"
        self.frames = 0
        self.border_title = "world"

    def set_strips(self, strips: list[Strip]) -> None:
        self.strips = strips
        self.frames += 1
        self.refresh()

    def set_placeholder(self, text: str) -> None:
        self.placeholder = text
        if not self.strips:
            self.refresh()

    def on_resize(self) -> None:
        self.post_message(self.Resized(self.size.width, self.size.height))

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        if y < len(self.strips):
            return self.strips[y].crop_extend(0, width, None)
        if not self.strips and y == self.size.height // 2:
            text = self.placeholder[:width]
            pad = max(0, (width - len(text)) // 2)
            return Strip([Segment(" " * pad), Segment(text, Style(dim=True, italic=True))]).crop_extend(0, width, None)
        return Strip.blank(width)
