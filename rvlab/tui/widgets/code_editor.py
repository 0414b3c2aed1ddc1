"""The skill code: an editable Python editor (streamed into while the planner writes), problems, and a diff
against the previous attempt."""

from __future__ import annotations

import difflib
from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical, VerticalScroll
from textual.widgets import ContentSwitcher, Static, TextArea


def diff_text(old: str, new: str, old_name: str = "previous attempt", new_name: str = "this attempt") -> Text:
    lines = list(difflib.unified_diff(old.splitlines(), new.splitlines(), old_name, new_name, lineterm=""))
    if not lines:
        return Text("no changes from the previous attempt", style="dim")
    out = Text()
    for line in lines:
        style = ("bold" if line.startswith(("---", "+++")) else "green" if line.startswith("+")
                 else "red" if line.startswith("-") else "cyan" if line.startswith("@@") else "")
        out.append(line + "\n", style=style)
    return out


class CodeEditor(TextArea):
    """TextArea with Python highlighting; Escape leaves the editor (so the lab's keys work again)."""

    BINDINGS = [Binding("escape", "leave", "leave editor", show=True)]

    def action_leave(self) -> None:
        self.screen.set_focus(None)

    async def _on_key(self, event: Any) -> None:
        if event.key == "escape":  # TextArea would move focus to the next widget instead
            event.stop()
            event.prevent_default()
            self.action_leave()
            return
        await super()._on_key(event)


class CodePanel(Vertical):
    """`set_code(code, attempt)`, `stream(text)`, `show_diff(bool)`, `editable`; `code` is what is shown."""

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.previous: str = ""
        self.attempt = 0
        self.diffing = False
        self._streaming = False
        self.border_title = "code"

    def compose(self) -> ComposeResult:
        with ContentSwitcher(initial="editor", id="code-switcher"):
            yield CodeEditor.code_editor("", language="python", read_only=True, id="editor",
                                         placeholder="the planner's code appears here")
            with VerticalScroll(id="diff"):
                yield Static(id="diff-text")
        yield Static("", id="problems")

    @property
    def editor(self) -> CodeEditor:
        return self.query_one("#editor", CodeEditor)

    @property
    def code(self) -> str:
        return self.editor.text

    @property
    def editable(self) -> bool:
        return not self.editor.read_only

    @editable.setter
    def editable(self, value: bool) -> None:
        self.editor.read_only = not value
        self.set_class(value, "-editable")
        self._title()

    def _title(self) -> None:
        parts = ["code"]
        if self.attempt:
            parts.append(f"attempt {self.attempt}")
        if self._streaming:
            parts.append("writing…")
        if self.editable:
            parts.append("editable")
        if self.diffing:
            parts.append("diff")
        self.border_title = " · ".join(parts)

    def begin_stream(self, attempt: int) -> None:
        if self.editor.text and not self._streaming:
            self.previous = self.editor.text if attempt > 1 else self.previous
        self.attempt = attempt
        self._streaming = True
        self.editor.load_text("")
        self._title()

    def stream(self, text: str) -> None:
        if not self._streaming:
            self.begin_stream(self.attempt or 1)
        editor = self.editor
        editor.insert(text, editor.document.end, maintain_selection_offset=False)
        editor.scroll_end(animate=False)

    def set_code(self, code: str, attempt: int, problems: list[str] | None = None) -> None:
        if attempt <= 1:
            self.previous = ""
        elif not self._streaming and self.editor.text and self.attempt != attempt:
            self.previous = self.editor.text
        self.attempt = attempt
        self._streaming = False
        self.editor.load_text(code)
        self.set_problems(problems or [])
        if self.diffing:
            self._render_diff()
        self._title()

    def set_problems(self, problems: list[str]) -> None:
        box = self.query_one("#problems", Static)
        if problems:
            box.update(Text("\n".join("⚠ " + p for p in problems), style="yellow"))
            box.display = True
        else:
            box.update("")
            box.display = False

    @property
    def has_previous(self) -> bool:
        return bool(self.previous)

    def show_diff(self, on: bool) -> None:
        self.diffing = on
        if on:
            self._render_diff()
        self.query_one("#code-switcher", ContentSwitcher).current = "diff" if on else "editor"
        self._title()

    def _render_diff(self) -> None:
        self.query_one("#diff-text", Static).update(diff_text(self.previous, self.editor.text))
