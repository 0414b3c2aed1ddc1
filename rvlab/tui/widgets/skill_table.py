"""The skill library as a table: name, version, description, tags, uses, success (successes of uses, as a rate),
last verified, and the search match score while searching. The selected skill stays selected across reloads."""

from __future__ import annotations

import time
from typing import Any, Iterable

from rich.text import Text
from textual.widgets import DataTable

COLUMNS = ("name", "v", "description", "tags", "uses", "success", "last verified", "match")


def success_text(uses: int, successes: int) -> Text:
    if not uses:
        return Text("–", style="dim")
    rate = successes / uses
    return Text(f"{successes}/{uses} {rate:.0%}", style="green" if rate >= 0.8 else "yellow" if rate >= 0.5 else "red")


def _verified(record: Any) -> Text:
    lv = getattr(record, "last_verified", None)
    if lv is None:
        return Text("never", style="dim")
    when = time.strftime("%Y-%m-%d %H:%M", time.localtime(lv.time)) if getattr(lv, "time", 0) else "?"
    return Text(("✓ " if lv.ok else "✗ ") + when, style="green" if lv.ok else "red")


class SkillTable(DataTable):
    """`show(records, scores=None)`; the row key is `name@version`."""

    def __init__(self, **kw: Any) -> None:
        super().__init__(cursor_type="row", zebra_stripes=True, **kw)
        self.refs: list[str] = []

    def on_mount(self) -> None:
        for c in COLUMNS:
            self.add_column(c, key=c)

    def show(self, records: Iterable[Any], scores: dict[str, float] | None = None, keep: bool = True) -> None:
        """`keep`: the same listing reloaded (after an action), so the selection stays; a new search starts at
        its best hit."""
        selected, row = (self.selected_ref, self.cursor_row) if keep else (None, 0)
        self.clear()
        self.refs = []
        for r in records:
            ref = f"{r.name}@{r.version}"
            score = "" if scores is None else f"{scores.get(ref, 0.0):.2f}"  # search similarity
            desc = r.description if len(r.description) <= 44 else r.description[:43] + "…"
            self.add_row(r.name, str(r.version), desc, ", ".join(r.tags), str(r.uses),
                         success_text(r.uses, r.successes), _verified(r), score, key=ref)
            self.refs.append(ref)
        if self.refs and keep:  # the same skill as before (another version of it, else the same row)
            name = selected.split("@")[0] if selected else None
            same = [i for i, ref in enumerate(self.refs) if ref == selected] or \
                   [i for i, ref in enumerate(self.refs) if name and ref.split("@")[0] == name]
            self.move_cursor(row=same[0] if same else min(row or 0, len(self.refs) - 1), animate=False)

    @property
    def selected_ref(self) -> str | None:
        if not self.refs or self.cursor_row is None or not (0 <= self.cursor_row < len(self.refs)):
            return None
        return self.refs[self.cursor_row]
