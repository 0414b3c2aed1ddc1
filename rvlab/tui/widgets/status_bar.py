"""The line that always says what the loop is doing or waiting for (the context on a second line when it does
not fit beside it; the text wraps rather than being cut off in a narrow terminal, the context is cut)."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static

MODES = ("idle", "busy", "waiting", "running", "error", "done")


class LoopStatus(Static):
    """`set(mode, text)`: mode is one of MODES (it picks the colour); `context` is shown on the right."""

    mode: reactive[str] = reactive("idle")
    # layout: the height is auto (one line, or two when the context does not fit beside the text), so a new
    # text or context must lay the line out again; a plain refresh kept the old height until the next resize
    text: reactive[str] = reactive("starting…", layout=True)
    context: reactive[str] = reactive("", layout=True)

    def set(self, mode: str, text: str, context: str | None = None) -> None:
        self.mode = mode if mode in MODES else "busy"
        self.text = text
        if context is not None:
            self.context = context

    def watch_mode(self, old: str, new: str) -> None:
        self.remove_class(f"-{old}")
        self.add_class(f"-{new}")

    def render(self) -> Text:
        badge = {"idle": "○", "busy": "◌", "waiting": "●", "running": "▶", "error": "✗", "done": "✓"}[self.mode]
        line = Text(f" {badge} {self.text}", style="bold")
        if self.context:
            width = self.size.width or 80
            if line.cell_len + len(self.context) + 2 <= width:
                line.append(" " * max(1, width - line.cell_len - len(self.context) - 1))
                line.append(self.context, style="dim")
            else:  # a line of its own, cut rather than wrapped: the rows below are the lab's (80x24)
                context = Text(self.context, style="dim")
                context.truncate(max(8, width - 4), overflow="ellipsis")
                line.append("\n   ")
                line.append_text(context)
        return line
