"""Override the verdict: the person's judgement (success or failure) and a note, recorded in the run."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, RadioButton, RadioSet

from rvlab.approval import VerdictDecision


class OverrideModal(ModalScreen["VerdictDecision | None"]):
    BINDINGS = [Binding("escape", "dismiss(None)", "cancel"), Binding("ctrl+s", "save", "override", priority=True)]

    def __init__(self, current_success: bool) -> None:
        super().__init__(classes="dialog")
        self.current = current_success

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog-box"):
            yield Label("Override the verdict", classes="dialog-title")
            with RadioSet(id="o-choice"):
                yield RadioButton("it succeeded", value=not self.current, id="o-success")
                yield RadioButton("it failed", value=self.current, id="o-failure")
            yield Label("note (why)")
            yield Input("", placeholder="e.g. the cube is in the box, the check's tolerance is too tight", id="o-note")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Override (ctrl+s)", id="override", variant="warning")
                yield Button("Cancel (esc)", id="cancel")

    def on_mount(self) -> None:
        self.query_one("#o-note", Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self.action_save()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        self.action_save() if event.button.id == "override" else self.dismiss(None)

    def action_save(self) -> None:
        success = self.query_one("#o-success", RadioButton).value
        note = self.query_one("#o-note", Input).value.strip()
        self.dismiss(VerdictDecision("override", success=bool(success), note=note))
