"""Edit a proposed task, or type your own: the result is a proposal dict for `ProposalDecision`."""

from __future__ import annotations

import json
from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static, TextArea


def proposal_problems(proposal: dict[str, Any], observation: dict[str, Any] | None) -> list[str]:
    """The curriculum's own validation of a person's task (checks' arguments, names, geometry)."""
    try:
        from rvlab.agents.curriculum import TaskProposal, validate_proposal
    except ImportError:
        return []
    try:
        task = TaskProposal.from_dict(proposal)
    except (KeyError, TypeError, ValueError) as exc:
        return [f"not a task: {exc}"]
    if observation is None:
        return []
    try:
        return list(validate_proposal(task, observation, ()))
    except Exception as exc:  # validation must never take the lab down
        return [f"could not validate: {exc}"]


class ProposalModal(ModalScreen["dict | None"]):
    """Fields of a proposal; ctrl+s saves (twice when the curriculum's validation has objections)."""

    BINDINGS = [Binding("escape", "dismiss(None)", "cancel"), Binding("ctrl+s", "save", "save", priority=True)]

    def __init__(self, proposal: dict[str, Any], observation: dict[str, Any] | None = None) -> None:
        super().__init__(classes="dialog")
        self.proposal = dict(proposal)
        self.observation = observation
        self._warned: list[str] = []

    def compose(self) -> ComposeResult:
        p = self.proposal
        with Vertical(classes="dialog-box -wide"):
            yield Label("Edit the task", classes="dialog-title")
            yield Label("name")
            yield Input(str(p.get("name", "")), id="p-name")
            yield Label("description")
            yield Input(str(p.get("description", "")), id="p-description")
            yield Label("success criteria")
            yield Input(str(p.get("success_criteria", "")), id="p-criteria")
            yield Label("difficulty (1-10)")
            yield Input(str(p.get("difficulty", 1)), id="p-difficulty", type="integer")
            yield Label("checks (JSON, one check per line)")
            checks = "\n".join(json.dumps(c) for c in p.get("checks") or [])
            yield TextArea(checks, id="p-checks", language="json", classes="checks-editor")
            yield Static("", id="p-problems", classes="dialog-help")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Save (ctrl+s)", id="save", variant="primary")
                yield Button("Cancel (esc)", id="cancel")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        if event.button.id == "save":
            self.action_save()
        else:
            self.dismiss(None)

    def collect(self) -> tuple[dict[str, Any] | None, list[str]]:
        get = lambda wid: self.query_one(wid, Input).value.strip()  # noqa: E731
        problems: list[str] = []
        checks: list[Any] = []
        raw = self.query_one("#p-checks", TextArea).text.strip()
        if raw:
            try:
                parsed = json.loads(raw) if raw.startswith("[") else [json.loads(l) for l in raw.splitlines() if l.strip()]
                checks = parsed if isinstance(parsed, list) else [parsed]
            except json.JSONDecodeError as exc:
                problems.append(f"checks: not JSON ({exc.msg} at line {exc.lineno})")
        try:
            difficulty = int(get("#p-difficulty") or 1)
        except ValueError:
            difficulty = 1
            problems.append("difficulty: a whole number from 1 to 10")
        if not get("#p-name"):
            problems.append("name: required")
        if problems:
            return None, problems
        proposal = dict(self.proposal)
        proposal.update(name=get("#p-name"), description=get("#p-description"), success_criteria=get("#p-criteria"),
                        difficulty=difficulty, checks=checks, source="user")
        return proposal, []

    def action_save(self) -> None:
        proposal, problems = self.collect()
        box = self.query_one("#p-problems", Static)
        if proposal is None:
            box.update(Text("\n".join("✗ " + p for p in problems), style="red"))
            return
        objections = proposal_problems(proposal, self.observation)
        if objections and objections != self._warned:
            self._warned = objections
            box.update(Text("\n".join("⚠ " + p for p in objections) + "\nctrl+s again to use it anyway",
                            style="yellow"))
            return
        self.dismiss(proposal)


class TaskTextModal(ModalScreen["dict | None"]):
    """Type your own task ("stack the red cube on the green one"); becomes a proposal with checks if it can."""

    BINDINGS = [Binding("escape", "dismiss(None)", "cancel")]

    def __init__(self, observation: dict[str, Any] | None, completed: list[str] | None = None) -> None:
        super().__init__(classes="dialog")
        self.observation = observation or {}
        self.completed = completed or []

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog-box -wide"):
            yield Label("Your own task", classes="dialog-title")
            yield Input(placeholder="e.g. stack the red cube on the green one · put cube_blue in the box", id="task-text")
            yield Static("Enter to use it, Escape to cancel. Phrases about stacking, boxes and moving to x, y get "
                         "checks; anything else is judged by the LLM critic alone.", id="task-help",
                         classes="dialog-help")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        from rvlab.agents.curriculum import proposal_from_user_text

        try:
            result = proposal_from_user_text(event.value, self.observation, self.completed)
        except Exception as exc:
            self.query_one("#task-help", Static).update(Text(f"✗ {exc}", style="red"))
            return
        if result.proposal is None:
            self.query_one("#task-help", Static).update(Text("\n".join("✗ " + p for p in result.problems),
                                                             style="red"))
            return
        self.dismiss(result.proposal.to_dict())
