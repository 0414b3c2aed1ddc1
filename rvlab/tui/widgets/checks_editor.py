"""A task's checks to edit: the JSON (one check a line) above, each check's readable line and the problems
below, redrawn as the person types. The text is never replaced behind the person's back: a check that does
not parse or validate is shown with its problem and stays as typed until they fix it."""

from __future__ import annotations

import re
from typing import Any, Mapping, Sequence

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Static, TextArea

from rvlab.tui.checks_text import (CRITIC_ONLY, checks_to_text, parse_checks_text, readable_check,
                                   vocabulary_problems)

_INDEX = re.compile(r"^checks\[(\d+)\]: ")


class ChecksEditor(Vertical):
    """`validate()` -> (normalised checks, []) or (None, problems); `edited` says whether the person changed
    the text since `set_checks`; `show_objections` adds warnings (validate_proposal's) below the checks."""

    def __init__(self, checks: Sequence[Any] | None, observation: Mapping[str, Any] | None, *,
                 editor_id: str = "checks-json", **kw: Any) -> None:
        super().__init__(**kw)
        self.observation = observation
        self.editor_id = editor_id
        self._initial = checks_to_text(checks)
        self._objections: list[str] = []

    def compose(self) -> ComposeResult:
        yield TextArea(self._initial, id=self.editor_id, language="json", classes="checks-editor")
        yield Static("", classes="checks-readable")
        yield Static("", classes="checks-problems")

    def on_mount(self) -> None:
        self.refresh_view()

    @property
    def editor(self) -> TextArea:
        return self.query_one(TextArea)

    @property
    def text(self) -> str:
        return self.editor.text

    @property
    def edited(self) -> bool:
        return self.text.strip() != self._initial.strip()

    def set_checks(self, checks: Sequence[Any] | None) -> None:
        """Show freshly derived checks (the caller decides whether the person's edit may be replaced)."""
        self._initial = checks_to_text(checks)
        self._objections = []
        self.editor.load_text(self._initial)
        self.refresh_view()

    def validate(self) -> tuple[list[dict[str, Any]] | None, list[str]]:
        """The checks as the core will evaluate them, or None and every problem (JSON, vocabulary, names)."""
        checks, problems = parse_checks_text(self.text)
        if checks is None:
            return None, problems
        normalised, problems = vocabulary_problems(checks, self.observation)
        return (None, problems) if problems else (normalised, [])

    def show_objections(self, objections: Sequence[str]) -> None:
        self._objections = list(objections)
        self.refresh_view()

    def on_text_area_changed(self, event: TextArea.Changed) -> None:
        event.stop()
        self._objections = []  # they were about the text before this edit
        self.refresh_view()

    def refresh_view(self) -> None:
        readable = self.query_one(".checks-readable", Static)
        problems_box = self.query_one(".checks-problems", Static)
        checks, parse_errors = parse_checks_text(self.text)
        if checks is None:
            readable.update(Text("the checks above do not parse yet; fix them (your text is kept)", style="dim"))
            problems_box.update(Text("\n".join("✗ " + p for p in parse_errors), style="red"))
            return
        if not checks:
            readable.update(Text(CRITIC_ONLY, style="bold yellow"))
            problems_box.update(self._objection_text())
            return
        _, problems = vocabulary_problems(checks, self.observation)
        by_index: dict[int, list[str]] = {}
        general: list[str] = []
        for p in problems:
            m = _INDEX.match(p)
            (by_index.setdefault(int(m[1]), []) if m else general).append(p)
        text = Text()
        text.append(f"{len(checks)} check{'s' if len(checks) != 1 else ''}:\n", style="bold dim")
        for i, check in enumerate(checks):
            bad = i in by_index
            text.append("  ✗ " if bad else "  • ", style="red" if bad else "cyan")
            text.append(readable_check(check) + "\n", style="red" if bad else "cyan")
        text.rstrip()
        readable.update(text)
        shown = Text("\n".join("✗ " + p for p in problems), style="red") if problems else self._objection_text()
        problems_box.update(shown)

    def _objection_text(self) -> Text:
        if not self._objections:
            return Text("")
        return Text("\n".join("⚠ " + p for p in self._objections) + "\nctrl+s again to use it anyway",
                    style="yellow")
