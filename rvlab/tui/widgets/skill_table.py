"""The skill library as a table: name, version, uses, success (successes of uses, as a rate), tags, last
verified, description, and the search match score while searching. Sorted and filtered by its `TableView`
(`s`, a header click, `f` on the Skills screen). The selected skill stays selected across reloads."""

from __future__ import annotations

import time
from typing import Any, Iterable

from rich.text import Text
from textual.message import Message
from textual.widgets import DataTable

from rvlab.tui.table_view import TableView

COLUMNS = ("name", "v", "uses", "success", "tags", "last verified", "description", "match")
"""Uses and success next to the name, the free text last: a half-screen table clipped the columns after a long
description, so the tags, uses and success were off screen."""
NAME_WIDTH, TAGS_WIDTH, DESCRIPTION_WIDTH = 28, 22, 40


def success_text(uses: int, successes: int) -> Text:
    if not uses:
        return Text("–", style="dim")
    rate = successes / uses
    return Text(f"{successes}/{uses} {rate:.0%}", style="green" if rate >= 0.8 else "yellow" if rate >= 0.5 else "red")


def _cut(text: str, width: int) -> str:
    return text if len(text) <= width else text[: width - 1] + "…"


def _verified(record: Any) -> Text:
    lv = getattr(record, "last_verified", None)
    if lv is None:
        return Text("never", style="dim")
    when = time.strftime("%Y-%m-%d %H:%M", time.localtime(lv.time)) if getattr(lv, "time", 0) else "?"
    return Text(("✓ " if lv.ok else "✗ ") + when, style="green" if lv.ok else "red")


def sort_value(record: Any, column: str, scores: dict[str, float] | None = None) -> Any:
    """The value a column sorts by (None: no value, listed last): the success rate, not its text."""
    if column == "name":
        return record.name
    if column == "v":
        return record.version
    if column == "uses":
        return record.uses
    if column == "success":
        return record.successes / record.uses if record.uses else None
    if column == "tags":
        return ", ".join(record.tags) or None
    if column == "last verified":
        lv = getattr(record, "last_verified", None)
        return getattr(lv, "time", None) if lv is not None else None
    if column == "description":
        return record.description
    if column == "match":
        return None if scores is None else scores.get(f"{record.name}@{record.version}")
    return None


def search_text(record: Any) -> str:
    """What the filter looks in: the name, the tags and the description."""
    return f"{record.name} {' '.join(record.tags)} {record.description}"


class SkillTable(DataTable):
    """`show(records, scores=None)`; the row key is `name@version`. `view` sorts and filters what is shown
    (`rewrite()` after changing it); `total` is how many records the last `show` had."""

    def __init__(self, **kw: Any) -> None:
        super().__init__(cursor_type="row", zebra_stripes=True, **kw)
        self.refs: list[str] = []
        self.view = TableView(cycle=("uses", "success", "name", "last verified"),
                              descending=frozenset({"uses", "success", "last verified", "match"}))
        self._records: list[Any] = []
        self._scores: dict[str, float] | None = None

    @property
    def total(self) -> int:
        return len(self._records)

    def on_mount(self) -> None:
        for c in COLUMNS:
            self.add_column(c, key=c)

    def show(self, records: Iterable[Any], scores: dict[str, float] | None = None, keep: bool = True) -> None:
        """`keep`: the same listing reloaded (after an action), so the selection stays; a new search starts at
        its best hit."""
        self._records, self._scores = list(records), scores
        self.rewrite(keep)

    def rewrite(self, keep: bool = True) -> None:
        """Draw the records of the last `show` again, as the view sorts and filters them."""
        selected, row = (self.selected_ref, self.cursor_row) if keep else (None, 0)
        scores = self._scores
        self.clear()
        self.refs = []
        for r in self.view.apply(self._records, search_text, lambda rec, col: sort_value(rec, col, scores)):
            ref = f"{r.name}@{r.version}"
            score = "" if scores is None else f"{scores.get(ref, 0.0):.2f}"  # search similarity
            self.add_row(_cut(r.name, NAME_WIDTH), str(r.version), str(r.uses), success_text(r.uses, r.successes),
                         _cut(", ".join(r.tags), TAGS_WIDTH), _verified(r), _cut(r.description, DESCRIPTION_WIDTH),
                         score, key=ref)
            self.refs.append(ref)
        if self.refs and keep:  # the same skill as before (another version of it, else the same row)
            name = selected.split("@")[0] if selected else None
            same = [i for i, ref in enumerate(self.refs) if ref == selected] or \
                   [i for i, ref in enumerate(self.refs) if name and ref.split("@")[0] == name]
            self.move_cursor(row=same[0] if same else min(row or 0, len(self.refs) - 1), animate=False)

    def on_data_table_header_selected(self, event: DataTable.HeaderSelected) -> None:
        """A click on a column header sorts by it (again: the other way)."""
        event.stop()
        self.view.click(str(event.column_key.value))
        self.rewrite()
        self.post_message(SkillTable.ViewChanged())

    class ViewChanged(Message):
        """The table's sort or filter changed (the screen says so in its status line)."""

    @property
    def selected_ref(self) -> str | None:
        if not self.refs or self.cursor_row is None or not (0 <= self.cursor_row < len(self.refs)):
            return None
        return self.refs[self.cursor_row]
