"""Store the verified skill: name, description and tags editable before storing."""

from __future__ import annotations

import re

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static

from rvlab.approval import StoreDecision

NAME_RE = re.compile(r"^[a-z][a-z0-9_]{2,59}$")


class StoreModal(ModalScreen[StoreDecision]):
    BINDINGS = [Binding("escape", "skip", "don't store"), Binding("ctrl+s", "store", "store", priority=True)]

    def __init__(self, name: str, description: str, tags: list[str] | None = None) -> None:
        super().__init__(classes="dialog")
        self.skill_name = name
        self.description = description
        self.tags = tags or []

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog-box -wide"):
            yield Label("Store as a skill", classes="dialog-title")
            yield Label("name (lower_case_with_underscores)")
            yield Input(self.skill_name, id="s-name")
            yield Label("description (what retrieval searches)")
            yield Input(self.description, id="s-description")
            yield Label("tags (comma separated)")
            yield Input(", ".join(self.tags), id="s-tags")
            yield Static("", id="s-problems", classes="dialog-help")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Store (ctrl+s)", id="store", variant="success")
                yield Button("Don't store (esc)", id="skip")

    def on_mount(self) -> None:
        self.query_one("#s-name", Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self.action_store()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        self.action_store() if event.button.id == "store" else self.action_skip()

    def action_store(self) -> None:
        name = self.query_one("#s-name", Input).value.strip()
        if not NAME_RE.match(name):
            self.query_one("#s-problems", Static).update(
                Text("✗ name: 3-60 characters, lower case letters, digits and _, starting with a letter", style="red"))
            return
        description = self.query_one("#s-description", Input).value.strip()
        tags = [t.strip() for t in self.query_one("#s-tags", Input).value.split(",") if t.strip()]
        self.dismiss(StoreDecision("store", name=name, description=description, tags=tags))

    def action_skip(self) -> None:
        self.dismiss(StoreDecision("skip"))
