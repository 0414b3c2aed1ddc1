"""Generic dialogs: a problem with its fix (never a traceback), a yes/no question, a one-line answer."""

from __future__ import annotations

from typing import Sequence

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static

from rvlab.tui.errors import Problem


class ProblemModal(ModalScreen[str]):
    """Shows a `Problem`; dismisses with the id of the button pressed ("close" on Escape)."""

    BINDINGS = [Binding("escape", "dismiss('close')", "close")]

    def __init__(self, problem: Problem, actions: Sequence[tuple[str, str]] = (("close", "Close"),)) -> None:
        super().__init__(classes="dialog")
        self.problem = problem
        self.actions = list(actions)

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog-box -error"):
            yield Label(self.problem.title, classes="dialog-title")
            yield Static(Text(self.problem.message), id="problem-message")
            if self.problem.fix:
                yield Static(Text.assemble(("fix: ", "bold"), self.problem.fix), id="problem-fix")
            with Horizontal(classes="dialog-buttons"):
                for i, (action, label) in enumerate(self.actions):
                    yield Button(label, id=f"act-{action}", variant="primary" if i == 0 else "default")

    def on_mount(self) -> None:
        # none when the lab quits while the dialog is opening (ctrl+q at once): the app is going anyway
        buttons = self.query(Button)
        if buttons:
            buttons.first().focus()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        self.dismiss((event.button.id or "act-close").removeprefix("act-"))


class ConfirmModal(ModalScreen[bool]):
    BINDINGS = [Binding("escape", "dismiss(False)", "cancel"), Binding("y", "dismiss(True)", "yes"),
                Binding("n", "dismiss(False)", "no")]

    def __init__(self, question: str, yes: str = "Yes") -> None:
        super().__init__(classes="dialog")
        self.question = question
        self.yes = yes

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog-box"):
            yield Static(self.question, classes="dialog-title")
            with Horizontal(classes="dialog-buttons"):
                yield Button(f"{self.yes} (y)", id="yes", variant="error")
                yield Button("No (n)", id="no")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        self.dismiss(event.button.id == "yes")


class AskModal(ModalScreen["str | None"]):
    """One line of input; Enter answers, Escape cancels (None)."""

    BINDINGS = [Binding("escape", "dismiss(None)", "cancel")]

    def __init__(self, title: str, value: str = "", placeholder: str = "", help_text: str = "") -> None:
        super().__init__(classes="dialog")
        self.title_text = title
        self.value = value
        self.placeholder = placeholder
        self.help_text = help_text

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog-box"):
            yield Label(self.title_text, classes="dialog-title")
            yield Input(self.value, placeholder=self.placeholder, id="answer")
            yield Static(self.help_text, id="ask-help", classes="dialog-help")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self.dismiss(event.value)

    def show_problems(self, problems: Sequence[str]) -> None:
        self.query_one("#ask-help", Static).update(Text("\n".join("⚠ " + p for p in problems), style="yellow"))


