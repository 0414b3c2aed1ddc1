"""The current task: name, difficulty, description, success criteria, checks (readable, one a line, or the
critic-only label), required skills, and the loop's decomposition of it into sub-goals."""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual.widgets import Static

from rvlab.goals.readback import readback
from rvlab.tui.checks_text import CRITIC_ONLY, ORIGIN_TEXT, readable_check
from rvlab.tui.decomposition import render_decomposition
from rvlab.tui.history import task_number


class TaskCard(Static):
    """`show(proposal)` draws a proposal dict; `stream(text)` shows the curriculum writing one;
    `show_decomposition(d)` adds the sub-goals (a new proposal clears them: they belong to one task)."""

    def __init__(self, **kw: Any) -> None:
        super().__init__("no task yet", **kw)
        self.proposal: dict[str, Any] | None = None
        self.decomposition: dict[str, Any] | None = None
        self._stream = ""
        self.border_title = "task"

    def show(self, proposal: dict[str, Any] | None, task_id: int | None = None) -> None:
        self.proposal = proposal
        self.decomposition = None
        self._stream = ""
        if task_id is not None:
            self.border_title = f"task {task_number(task_id)}"
        self._redraw()

    def show_decomposition(self, decomposition: dict[str, Any] | None, task_id: int | None = None) -> None:
        self.decomposition = decomposition
        if task_id is not None:
            self.border_title = f"task {task_number(task_id)}"
        self._redraw()

    def _redraw(self) -> None:
        text = self.render_proposal(self.proposal) if self.proposal else Text("no task yet", style="dim")
        if self.decomposition:
            text = text + Text("\n") + render_decomposition(self.decomposition)
        self.update(text)

    def stream(self, text: str) -> None:
        self._stream = (self._stream + text)[-1200:]
        self.update(Text("proposing…\n", style="italic dim") + Text(self._stream, style="dim"))

    @staticmethod
    def render_proposal(p: dict[str, Any]) -> Text:
        text = Text()
        text.append(str(p.get("name", "?")), style="bold")
        difficulty = p.get("difficulty")
        if difficulty is not None:
            text.append(f"   difficulty {difficulty}", style="dim")
        if p.get("source") in ("user", "suite"):
            text.append("   (your task)" if p["source"] == "user" else "   (from the task file)", style="italic dim")
        text.append("\n")
        if p.get("description"):
            text.append(str(p["description"]) + "\n")
        if p.get("success_criteria"):
            text.append("success when: ", style="bold dim")
            text.append(str(p["success_criteria"]) + "\n")
        checks = p.get("checks") or []
        if checks:
            text.append("checks:", style="bold dim")
            origin = p.get("checks_origin")
            if origin in ORIGIN_TEXT and origin != "none":
                text.append(f" ({ORIGIN_TEXT[origin]})", style="dim")
            text.append("\n")
            for c in checks:
                text.append("  • " + readable_check(c) + "\n", style="cyan")
            text.append("reads: ", style="bold dim")  # the goal said back, for a person to approve or edit
            text.append(readback(checks) + "\n")
        else:
            text.append(CRITIC_ONLY + "\n", style="bold yellow")
        if p.get("required_skills"):
            text.append("uses: ", style="bold dim")
            text.append(", ".join(map(str, p["required_skills"])) + "\n")
        text.rstrip()
        return text
