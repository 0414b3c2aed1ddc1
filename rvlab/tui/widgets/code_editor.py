"""The skill code: an editable Python editor (streamed into while the planner writes), problems, and a diff
against the previous attempt."""

from __future__ import annotations

import difflib
import re
from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical, VerticalScroll
from textual.widgets import ContentSwitcher, Static, TextArea
from textual.widgets.text_area import Selection

_LINE = re.compile(r"\bline (\d+)")


def problem_line(problems: list[str]) -> int | None:
    """The 1-based line the first problem names ("syntax error at line 7: ..."), if any does."""
    for problem in problems:
        match = _LINE.search(problem)
        if match:
            return int(match.group(1))
    return None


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
    """TextArea with Python highlighting; Escape leaves the editor (so the lab's keys work again).

    It takes focus only when the person asks to edit (the lab's `e`, or a click while the code is editable),
    so a single-letter key never lands in the code by accident.
    """

    BINDINGS = [Binding("escape", "leave", "leave editor", show=True)]

    def on_mount(self) -> None:
        self.can_focus = False

    def start_editing(self) -> None:
        self.can_focus = True
        self.focus()

    def action_leave(self) -> None:
        self.screen.set_focus(None)
        self.can_focus = False

    def on_click(self) -> None:
        if not self.read_only and not self.has_focus:
            self.start_editing()

    async def _on_key(self, event: Any) -> None:
        if event.key == "escape":  # TextArea would move focus to the next widget instead
            event.stop()
            event.prevent_default()
            self.action_leave()
            return
        await super()._on_key(event)


class CodePanel(Vertical):
    """`set_code(code, attempt)`, `stream(text)`, `show_diff(bool)`, `editable`; `code` is what is shown.

    It remembers the code of each attempt of the current task (`reset()` forgets), so the diff compares this
    attempt with the one before it, as it ran (a person's edits included, see `mark_ran`).
    """

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.attempts: dict[int, str] = {}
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
        if not value:
            self.editor.can_focus = False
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
            parts.append("diff with the previous attempt")
        self.border_title = " · ".join(parts)

    def reset(self) -> None:
        """A new task: forget the attempts, clear the editor."""
        self.attempts = {}
        self.attempt = 0
        self._streaming = False
        self.editor.load_text("")
        self.set_problems([])
        if self.diffing:
            self.show_diff(False)
        self._title()

    def stream(self, text: str, attempt: int | None = None) -> None:
        if not self._streaming:
            self._streaming = True
            self.attempt = attempt or self.attempt or 1
            self.editor.load_text("")
            self._title()
        editor = self.editor
        editor.insert(text, editor.document.end, maintain_selection_offset=False)
        editor.scroll_end(animate=False)

    def set_code(self, code: str, attempt: int, problems: list[str] | None = None) -> None:
        self.attempt = attempt
        self.attempts[attempt] = code
        self._streaming = False
        self.editor.load_text(code)
        self.set_problems(problems or [])
        if self.diffing:
            self._render_diff()
        self._title()

    def mark_ran(self, code: str) -> None:
        if self.attempt:
            self.attempts[self.attempt] = code

    def point_at_problem(self, problems: list[str]) -> int | None:
        """Put the person in the editor at the line the first problem names (selected, scrolled to), so an
        edit the loop refused is fixed where it is wrong; returns that line (1-based) or None."""
        self.set_problems(problems)
        line = problem_line(problems)
        editor = self.editor
        if self.diffing:
            self.show_diff(False)
        editor.start_editing()
        if line is not None and 1 <= line <= editor.document.line_count:
            row = line - 1
            editor.selection = Selection((row, 0), (row, len(editor.document.get_line(row))))
            editor.scroll_cursor_visible(center=True)
        return line

    def set_problems(self, problems: list[str]) -> None:
        box = self.query_one("#problems", Static)
        if problems:
            box.update(Text("\n".join("⚠ " + p for p in problems), style="yellow"))
            box.display = True
        else:
            box.update("")
            box.display = False

    @property
    def previous(self) -> str:
        earlier = [a for a in self.attempts if a < self.attempt]
        return self.attempts[max(earlier)] if earlier else ""

    @property
    def has_previous(self) -> bool:
        return any(a < self.attempt for a in self.attempts)

    def show_diff(self, on: bool) -> None:
        self.diffing = on
        if on:
            self._render_diff()
        self.query_one("#code-switcher", ContentSwitcher).current = "diff" if on else "editor"
        self._title()

    def _render_diff(self) -> None:
        earlier = [a for a in self.attempts if a < self.attempt]
        label = f"attempt {max(earlier)}" if earlier else "nothing"
        self.query_one("#diff-text", Static).update(diff_text(self.previous, self.editor.text, label,
                                                              f"attempt {self.attempt}"))
