"""The verdict: each programmatic check with its numbers (or the critic-only label when the task had none), the
LLM critic's reasoning and confidence, agreement.

A stopped attempt is not judged (the loop runs no check on a world it put back): its verdict carries no check
results, which alone would read as a task without checks. So the panel is told how the attempt ended and which
checks the task has, and says "not judged" with the checks that did not run.
"""

from __future__ import annotations

import json
from typing import Any, Sequence

from rich.text import Text
from textual.widgets import Static

from rvlab.tui.checks_text import CRITIC_ONLY, readable_check

NOT_JUDGED = "not judged: you stopped the attempt, so no check ran and the critic was not asked"


def _yn(v: Any) -> str:
    return "–" if v is None else ("success" if v else "failure")


def _measured(m: Any) -> str:
    if not isinstance(m, dict) or not m:
        return ""

    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4f}"
        if isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
            return "[" + ", ".join(f"{x:.3f}" if isinstance(x, float) else str(x) for x in v) + "]"
        return json.dumps(v) if not isinstance(v, str) else v

    return "  " + ", ".join(f"{k}={fmt(v)}" for k, v in m.items())


class VerdictPanel(Static):
    """`show(verdict, decided, attempt=, ended=, planned=)`; `stream(text)` while the critic writes; `clear()`.

    `attempt` is the attempt the verdict is of, so the lab clears it once the next attempt starts (a verdict
    left over from attempt 1 beside attempt 2's code reads as attempt 2's)."""

    def __init__(self, **kw: Any) -> None:
        super().__init__("no verdict yet", **kw)
        self.verdict: dict[str, Any] | None = None
        self.decision = ""
        self.attempt = 0
        self.ended = ""
        self.planned: list[Any] = []
        self._stream = ""
        self.border_title = "verdict"

    def clear(self) -> None:
        self.verdict, self.decision, self._stream = None, "", ""
        self.attempt, self.ended, self.planned = 0, "", []
        self.set_class(False, "-success")
        self.set_class(False, "-failure")
        self.update(Text("no verdict yet", style="dim"))

    def stream(self, text: str) -> None:
        self._stream = (self._stream + text)[-800:]
        self.update(Text("the critic is judging…\n", style="italic dim") + Text(self._stream, style="dim"))

    def show(self, verdict: dict[str, Any], decided: str = "", *, attempt: int = 0, ended: str = "",
             planned: Sequence[Any] = ()) -> None:
        self.verdict = verdict
        self.decision = decided
        self.attempt, self.ended, self.planned = attempt, ended, list(planned)
        self._stream = ""
        ok = bool(verdict.get("success"))
        self.set_class(ok, "-success")
        self.set_class(not ok, "-failure")
        self.update(self.render_verdict(verdict, decided, ended=ended, planned=planned))

    def mark(self, decided: str) -> None:
        if self.verdict is not None:
            self.show(self.verdict, decided, attempt=self.attempt, ended=self.ended, planned=self.planned)

    @staticmethod
    def render_verdict(v: dict[str, Any], decided: str = "", *, ended: str = "", planned: Sequence[Any] = ()
                       ) -> Text:
        """The verdict as text. `ended` is how the attempt ended ("stopped": not judged) and `planned` the
        task's checks, named as not run when the verdict has no results for them."""
        ok = bool(v.get("success"))
        stopped = ended == "stopped"
        text = Text()
        if stopped and not ok:
            text.append(" NOT JUDGED ", style="bold black on yellow")
        else:
            text.append(" SUCCESS " if ok else " FAILURE ", style="bold black on green" if ok else "bold white on red")
        if v.get("policy"):
            text.append(f"  policy {v['policy']}", style="dim")
        if decided:
            text.append(f"  → {decided}", style="bold")
        text.append("\n")
        if v.get("reason"):
            text.append(str(v["reason"]) + "\n", style="italic")
        if v.get("reused"):  # direct reuse (loop.reuse): the library skill's call, no planner call
            text.append(f"reused, not planned: {v['reused']}\n", style="bold cyan")
        checks = v.get("checks") or []
        if checks:
            text.append(f"checks: {_yn(v.get('checks_passed'))}\n", style="bold")
            for c in checks:
                passed = bool(c.get("passed"))
                text.append("  ✓ " if passed else "  ✗ ", style="green" if passed else "red")
                name = str(c.get("name", (c.get("check") or {}).get("check", "?")))
                text.append(name, style="bold")
                detail = str(c.get("detail") or "")
                if detail.startswith(name + ": "):
                    detail = detail[len(name) + 2:]
                if detail:  # the detail carries the measured numbers; the raw dict only when it is missing
                    text.append(f"  {detail}\n", style="" if passed else "red")
                else:
                    text.append(_measured(c.get("measured")) + "\n", style="dim")
        elif stopped:
            text.append(NOT_JUDGED + "\n", style="bold yellow")
            for check in planned:
                text.append("  · ", style="dim")
                text.append(readable_check(check), style="bold")
                text.append("  not run\n", style="dim")
        elif planned:
            text.append(f"checks: not evaluated ({len(planned)} in the task)\n", style="bold yellow")
        else:
            text.append(CRITIC_ONLY + "\n", style="bold yellow")
        critic = v.get("critic") or {}
        if critic:
            text.append("critic: ", style="bold")
            if critic.get("parsed", True) is False:
                text.append("no usable answer\n", style="yellow")
            else:
                text.append(_yn(critic.get("success")), style="green" if critic.get("success") else "red")
                conf = critic.get("confidence")
                if isinstance(conf, (int, float)):
                    text.append(f"  confidence {conf:.0%}", style="dim")
                text.append("\n")
            if critic.get("reasoning"):
                text.append("  " + str(critic["reasoning"]) + "\n", style="italic")
        agreement = v.get("agreement")
        if stopped and agreement is None:
            return text  # neither judge spoke: there is nothing to agree on
        text.append("agreement: ", style="bold")
        text.append("–" if agreement is None else ("yes" if agreement else "NO: the judges disagree"),
                    style="" if agreement in (None, True) else "bold yellow")
        return text
