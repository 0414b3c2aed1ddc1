"""One past attempt: its code, logs and verdict (from the Runs screen)."""

from __future__ import annotations

import json

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Label, Static, TabbedContent, TabPane, TextArea

from rvlab.tui.history import AttemptRow, TaskRow, task_number
from rvlab.tui.widgets.verdict_panel import VerdictPanel


class AttemptModal(ModalScreen[None]):
    BINDINGS = [Binding("escape", "dismiss", "close")]

    def __init__(self, task: TaskRow, attempt: AttemptRow) -> None:
        super().__init__(classes="dialog")
        self.task_row = task
        self.attempt_row = attempt

    def compose(self) -> ComposeResult:
        a = self.attempt_row
        with Vertical(classes="dialog-box -full"):
            yield Label(f"task {task_number(self.task_row.task_id)} {self.task_row.name} · attempt {a.attempt} · "
                        f"{'success' if a.success else 'failure' if a.success is not None else 'no verdict'}",
                        classes="dialog-title")
            with TabbedContent(initial="tab-code"):
                with TabPane("code", id="tab-code"):
                    yield TextArea.code_editor(a.code or "# no code recorded", language="python", read_only=True,
                                               id="attempt-code")
                with TabPane("logs", id="tab-logs"):
                    with VerticalScroll():
                        yield Static(self._logs(), id="attempt-logs")
                with TabPane("verdict", id="tab-verdict"):
                    with VerticalScroll():
                        yield Static(VerdictPanel.render_verdict(
                            a.verdict, ended=a.ended, planned=self.task_row.proposal.get("checks") or [])
                            if a.verdict else Text("no verdict"), id="attempt-verdict")

    def _logs(self) -> Text:
        a = self.attempt_row
        text = Text()
        text.append(f"ended: {a.ended or '?'}   wall {a.exec_wall_s or 0:.2f} s   sim {a.sim_time_s or 0:.2f} s   "
                    f"tokens {a.tokens}   LLM {a.llm_latency_s:.1f} s\n", style="bold")
        if a.error:
            text.append("error: " + json.dumps(a.error) + "\n", style="red")
        for p in a.problems:
            text.append("⚠ " + p + "\n", style="yellow")
        for line in a.logs:
            text.append(line + "\n")
        if a.reflection:
            text.append("\nreflection: " + str(a.reflection.get("root_cause", "")) + "\n", style="italic")
        return text
