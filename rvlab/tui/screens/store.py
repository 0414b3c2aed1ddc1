"""Store the verified skill: name, description and tags editable before storing.

The name a person types is checked against the one skill-name rule (`rvlab.skillcode`), the rule the loop's
store-time naming and the library apply, so a name this dialog accepts is one the library stores.
"""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static

from rvlab.approval import StoreDecision
from rvlab.skillcode import SKILL_NAME_RULE, valid_skill_name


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
            yield Label(f"name ({SKILL_NAME_RULE})")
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
        if not valid_skill_name(name):
            self.query_one("#s-problems", Static).update(Text(f"✗ name: {SKILL_NAME_RULE}", style="red"))
            return
        description = self.query_one("#s-description", Input).value.strip()
        tags = [t.strip() for t in self.query_one("#s-tags", Input).value.split(",") if t.strip()]
        self.dismiss(StoreDecision("store", name=name, description=description, tags=tags))

    def action_skip(self) -> None:
        self.dismiss(StoreDecision("skip"))
