"""Sorting and filtering a table screen's rows (Skills, Runs): plain Python, no textual.

A screen keeps one `TableView`: `s` steps through the columns worth sorting by (a header click sorts by that
column, a second click reverses), `f` types words that every shown row must contain. The screen asks the view
to order and filter its rows and to describe itself for the status line, so both screens behave alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence, TypeVar

T = TypeVar("T")


@dataclass
class TableView:
    """`cycle`: the columns `s` steps through (None, the table's own order, comes after the last);
    `descending`: columns sorted largest first on the first press (counts, rates, times)."""

    cycle: Sequence[str]
    descending: frozenset[str] = frozenset()
    sort: str | None = None
    reverse: bool = False
    words: list[str] = field(default_factory=list)

    def next_sort(self) -> None:
        """`s`: the next column of `cycle`, then back to the table's own order."""
        order: list[str | None] = [*self.cycle, None]
        i = order.index(self.sort) if self.sort in order else -1
        self.sort = order[(i + 1) % len(order)]
        self.reverse = self.sort in self.descending

    def click(self, column: str) -> None:
        """A header click: sort by that column; the same column again reverses the order."""
        if self.sort == column:
            self.reverse = not self.reverse
        else:
            self.sort, self.reverse = column, column in self.descending

    def set_filter(self, text: str) -> None:
        self.words = text.lower().split()

    def keeps(self, text: str) -> bool:
        """Whether a row whose searchable text is `text` stays under the filter (every word in it)."""
        low = text.lower()
        return all(w in low for w in self.words)

    def apply(self, items: Iterable[T], text_of: Callable[[T], str], value_of: Callable[[T, str], Any]) -> list[T]:
        """The items the filter keeps, in the chosen order; rows without a value for the column go last."""
        kept = [item for item in items if self.keeps(text_of(item))]
        if self.sort is None:
            return kept
        column = self.sort
        known = [item for item in kept if value_of(item, column) is not None]
        unknown = [item for item in kept if value_of(item, column) is None]
        known.sort(key=lambda item: value_of(item, column), reverse=self.reverse)
        return known + unknown

    def describe(self, shown: int, total: int) -> str:
        """For the status line: `sorted by uses ↓ · filter “stack”: 2 of 5`, or '' when neither is set."""
        parts = []
        if self.sort is not None:
            parts.append(f"sorted by {self.sort} {'↓' if self.reverse else '↑'}")
        if self.words:
            parts.append(f"filter “{' '.join(self.words)}”: {shown} of {total}")
        return " · ".join(parts)
