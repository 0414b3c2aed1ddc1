"""The footer of every lab screen: Textual's key footer, with the keys that do not fit dropped by priority.

Textual's footer lays every key out in one row and lets the row run off the right edge: at 80 columns the
lab's footer ended `... X cancel▏^p palette`, so `f1 help` and `^q quit` were never on the screen. Here the
keys are ranked (`keymap.footer_rank`: help and quit first, then the screen's own keys for this stage, then
the palette and the screen switches), the highest-ranked that fit are kept, and they are shown in their usual
order. Everything dropped is still a key, in the help (F1) and the palette (ctrl+p).
"""

from __future__ import annotations

from typing import Any

from textual.app import ComposeResult
from textual.events import Resize
from textual.widgets import Footer
from textual.widgets._footer import FooterKey

from rvlab.tui.keymap import PALETTE_RANK, footer_rank

PALETTE_EXTRA = 2  # the palette key's border-left and right padding (Footer's CSS)


def key_width(key: FooterKey) -> int:
    """Columns a (non-compact) footer key takes: ` key ` then `description `, as FooterKey renders it."""
    width = len(key.key_display) + 2 + (len(key.description) + 1 if key.description else 0)
    return width + (PALETTE_EXTRA if key.has_class("-command-palette") else 0)


def fit_keys(widths: list[int], ranks: list[int], room: int) -> list[bool]:
    """Which keys to keep: the best-ranked first (ties by position) while they fit in `room` columns."""
    keep = [False] * len(widths)
    used = 0
    for i in sorted(range(len(widths)), key=lambda i: (ranks[i], i)):
        if used + widths[i] <= room:
            keep[i] = True
            used += widths[i]
    return keep


class LabFooter(Footer):
    """A Footer that never runs off the edge (see the module docstring)."""

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self._laid_out_for = 0
        self._composed_for: tuple[Any, ...] | None = None

    def _shown(self) -> tuple[Any, ...]:
        """What the footer draws: its width and each shown key with its state (enabled, tooltip)."""
        keys = tuple((b.key, b.action, b.description, enabled, tooltip)
                     for _, b, enabled, tooltip in self.screen.active_bindings.values() if b.show)
        return self.size.width or self.app.size.width, keys, self.compact, self.show_command_palette

    async def recompose(self) -> None:
        """Compose the keys again only when what they show changed. Why: the lab refreshes its bindings on
        every loop event (what is valid changes without a key press), and a recompose mounts every key anew
        and restyles it; with a run's log lines that was a fifth of the lab's CPU time, for the same footer."""
        if not self.is_attached or self._pruning or not self._bindings_ready:
            await super().recompose()  # nothing to compare: Textual's own checks decide (a detached footer has no screen)
            return
        shown = self._shown()
        if shown == self._composed_for and self.children:
            return
        self._composed_for = shown
        await super().recompose()

    def compose(self) -> ComposeResult:
        keys = [w for w in super().compose() if isinstance(w, FooterKey)]
        room = self.size.width or self.app.size.width
        ranks = [PALETTE_RANK if k.has_class("-command-palette") else footer_rank(k.action) for k in keys]
        keep = fit_keys([key_width(k) for k in keys], ranks, room)
        self._laid_out_for = room
        for key, kept in zip(keys, keep):
            if kept:
                yield key

    def on_resize(self, event: Resize) -> None:
        if event.size.width != self._laid_out_for and self._bindings_ready:
            self.call_after_refresh(self.recompose)
