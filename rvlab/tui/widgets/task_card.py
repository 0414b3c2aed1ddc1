"""The current task: name, difficulty, description, success criteria, checks, required skills."""

from __future__ import annotations

import json
from typing import Any

from rich.text import Text
from textual.widgets import Static


def check_text(check: dict[str, Any]) -> str:
    args = {k: v for k, v in check.items() if k != "check"}
    inner = ", ".join(f"{k}={json.dumps(v)}" for k, v in args.items())
    return f"{check.get('check', '?')}({inner})"


class TaskCard(Static):
    """`show(proposal)` draws a proposal dict; `stream(text)` shows the curriculum writing one."""

    def __init__(self, **kw: Any) -> None:
        super().__init__("no task yet", **kw)
        self.proposal: dict[str, Any] | None = None
        self._stream = ""
        self.border_title = "task"

    def show(self, proposal: dict[str, Any] | None, task_id: int | None = None) -> None:
        self.proposal = proposal
        self._stream = ""
        if task_id is not None:
            self.border_title = f"task {task_id}"
        self.update(self.render_proposal(proposal) if proposal else Text("no task yet", style="dim"))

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
        if p.get("source") == "user":
            text.append("   (your task)", style="italic dim")
        text.append("\n")
        if p.get("description"):
            text.append(str(p["description"]) + "\n")
        if p.get("success_criteria"):
            text.append("success when: ", style="bold dim")
            text.append(str(p["success_criteria"]) + "\n")
        checks = p.get("checks") or []
        if checks:
            text.append("checks:\n", style="bold dim")
            for c in checks:
                text.append("  • " + (check_text(c) if isinstance(c, dict) else str(c)) + "\n", style="cyan")
        else:
            text.append("no checks: the LLM critic alone judges it\n", style="yellow")
        if p.get("required_skills"):
            text.append("uses: ", style="bold dim")
            text.append(", ".join(map(str, p["required_skills"])) + "\n")
        text.rstrip()
        return text
