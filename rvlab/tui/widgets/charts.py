"""Small charts for the Runs screen: a labelled sparkline."""

from __future__ import annotations

from typing import Any, Sequence

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Label, Sparkline


class MiniChart(Vertical):
    def __init__(self, title: str, **kw: Any) -> None:
        super().__init__(**kw)
        self.title = title
        self.values: list[float] = []

    def compose(self) -> ComposeResult:
        yield Label(self.title, classes="chart-title")
        yield Sparkline([], summary_function=max)

    def set_values(self, values: Sequence[float], caption: str = "") -> None:
        self.values = list(values)
        self.query_one(Sparkline).data = self.values or [0.0]
        self.query_one(Label).update(f"{self.title}  {caption}" if caption else self.title)
