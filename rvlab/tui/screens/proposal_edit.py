"""Edit a proposed task, or type your own: the result is a proposal dict for `ProposalDecision`.

Both dialogs show the checks before anything runs (readable, one a line) and let the person edit their
JSON; an edit that does not validate is shown with its problem and kept as typed (`ChecksEditor`).
"""

from __future__ import annotations

import threading
import time
from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static
from textual.worker import get_current_worker

from rvlab.goals.check import to_dicts
from rvlab.tui.checks_text import CRITIC_ONLY, ORIGIN_TEXT, proposal_objections
from rvlab.tui.derive import DeriveContext, Derived, asks_model, critic_only_task, derive_task
from rvlab.tui.widgets.checks_editor import ChecksEditor

DERIVE_POLL_S = 0.1
"""How often the derive worker looks up from the LLM call to see whether the dialog went away."""
PROGRESS_EVERY_S = 0.25
"""Streamed tokens are counted, and the count redrawn at most this often (not once a token)."""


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
            yield Label("checks (JSON, one check per line; none = judged by the LLM critic alone)")
            yield ChecksEditor(p.get("checks") or [], self.observation, editor_id="p-checks", id="p-checks-box")
            yield Static("", id="p-problems", classes="dialog-help")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Save (ctrl+s)", id="save", variant="primary")
                yield Button("Cancel (esc)", id="cancel")

    @property
    def checks_editor(self) -> ChecksEditor:
        return self.query_one(ChecksEditor)

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        if event.button.id == "save":
            self.action_save()
        else:
            self.dismiss(None)

    def collect(self) -> tuple[dict[str, Any] | None, list[str]]:
        get = lambda wid: self.query_one(wid, Input).value.strip()  # noqa: E731
        checks, problems = self.checks_editor.validate()
        checks = to_dicts(checks) if checks is not None else None  # typed checks; the dialog's result is a dict
        try:
            difficulty = int(get("#p-difficulty") or 1)
        except ValueError:
            difficulty = 1
            problems.append("difficulty: a whole number from 1 to 10")
        if not get("#p-name"):
            problems.append("name: required")
        if problems or checks is None:
            return None, problems
        proposal = dict(self.proposal)
        origin = "given" if self.checks_editor.edited else proposal.get("checks_origin", "given")
        proposal.update(name=get("#p-name"), description=get("#p-description"), success_criteria=get("#p-criteria"),
                        difficulty=difficulty, checks=checks, source="user",
                        checks_origin=origin if checks else "none")
        return proposal, []

    def action_save(self) -> None:
        proposal, problems = self.collect()
        box = self.query_one("#p-problems", Static)
        if proposal is None:
            box.update(Text("\n".join("✗ " + p for p in problems) + "\nnothing was saved; your text is kept",
                            style="red"))
            return
        box.update("")
        objections = proposal_objections(proposal, self.observation, require_checks=False)  # none: critic-only
        if objections and objections != self._warned:
            self._warned = objections
            self.checks_editor.show_objections(objections)
            return
        self.dismiss(proposal)


class ChecksDerived(Message):
    """The derive worker's answer (posted from its thread; `generation` drops answers to older text)."""

    def __init__(self, generation: int, derived: Derived | None, error: BaseException | None) -> None:
        super().__init__()
        self.generation = generation
        self.derived = derived
        self.error = error


class DeriveProgress(Message):
    """How much of the model's answer has streamed in so far."""

    def __init__(self, generation: int, chars: int) -> None:
        super().__init__()
        self.generation = generation
        self.chars = chars


class TaskTextModal(ModalScreen["dict | None"]):
    """Type your own task ("make a tower of all four cubes"): Enter derives its checks (phrase rules, else the
    session's LLM, in a worker), which are shown and editable; Enter again or ctrl+s uses the task."""

    BINDINGS = [Binding("escape", "dismiss(None)", "cancel"), Binding("ctrl+s", "use", "use it", priority=True)]

    def __init__(self, context: DeriveContext) -> None:
        super().__init__(classes="dialog")
        self.context = context
        self.derived: Derived | None = None  # what the review shows (None: nothing derived yet)
        self.proposal: dict[str, Any] | None = None
        self.deriving = ""  # the text being derived, while the worker runs
        self._generation = 0
        self._replace_ok = ""  # text whose new checks may replace the person's edited ones
        self._warned: list[str] = []

    @property
    def observation(self) -> dict[str, Any]:
        return self.context.observation

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog-box -wide"):
            yield Label("Your own task", classes="dialog-title")
            yield Input(placeholder="e.g. stack the red cube on the green one · make a tower of all four cubes",
                        id="task-text")
            yield Static(self._help(), id="task-help", classes="dialog-help")
            with Vertical(id="task-review"):
                yield Static("", id="task-summary")
                yield Label("checks (JSON, one check per line: edit them before anything runs)")
                yield ChecksEditor([], self.observation, editor_id="task-checks", id="task-checks-box")
                with Horizontal(classes="dialog-buttons"):
                    yield Button("Use it (ctrl+s)", id="use", variant="primary")
                    yield Button("Cancel (esc)", id="cancel")

    def on_mount(self) -> None:
        self.query_one("#task-review").display = False
        self.query_one("#task-text", Input).focus()

    def _help(self) -> str:
        model = self.context.model
        source = (f"the model ({model})" if model else "the model") if self.context.llm is not None else ""
        rest = (f"anything else is turned into checks by {source}" if source else
                "anything else is judged by the LLM critic alone (no model is connected yet)")
        return ("Enter derives the checks and shows them; nothing runs until you use the task. Phrases about "
                f"stacking, boxes and moving to x, y get checks from the phrase rules; {rest}.")

    @property
    def checks_editor(self) -> ChecksEditor:
        return self.query_one(ChecksEditor)

    def _say(self, text: str | Text, style: str = "") -> None:
        self.query_one("#task-help", Static).update(Text(text, style=style) if isinstance(text, str) else text)

    # -- typing and deriving ----------------------------------------------------------------------------------

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        text = event.value.strip()
        if not text:
            self._say("✗ type a task first", "red")
            return
        if self.deriving:
            if text == self.deriving:
                self._say(Text("still working on it…", style="italic"))
                return
        elif self.derived is not None and text == self.derived.text:
            self.action_use()  # Enter again: use what is shown
            return
        if self.derived is not None and self.checks_editor.edited and text != self._replace_ok:
            self._replace_ok = text
            self._say("⚠ you edited the checks below; Enter again derives checks for the new text and replaces "
                      "them (or ctrl+s uses the task as shown)", "yellow")
            return
        self.derive(text)

    def derive(self, text: str) -> None:
        """Start deriving checks for `text`; any answer to earlier text is dropped when it arrives."""
        self._generation += 1
        self.deriving = text
        self._replace_ok = ""
        if asks_model(text, self.context):
            self._say(Text(f"asking the model ({self.context.model}) for checks…", style="bold italic"))
        else:
            self._say(Text("deriving checks…", style="italic"))
        self._derive_worker(self._generation, text)

    @work(thread=True, exclusive=True, group="derive-checks", exit_on_error=False)
    def _derive_worker(self, generation: int, text: str) -> None:
        """The derivation in a daemon thread, watched from this worker: a Textual thread worker is joined when
        the app exits, and an LLM call can take minutes, so the worker returns as soon as it is cancelled (the
        dialog closed) and the call's answer, when it comes, is dropped."""
        worker = get_current_worker()
        outcome: dict[str, Any] = {}
        finished = threading.Event()
        streamed = [0, 0.0]  # characters so far, when the count was last posted

        def on_token(piece: str) -> None:
            streamed[0] += len(piece)
            now = time.monotonic()
            if now - streamed[1] >= PROGRESS_EVERY_S:
                streamed[1] = now
                self.post_message(DeriveProgress(generation, streamed[0]))

        def call() -> None:
            try:
                outcome["derived"] = derive_task(text, self.context, on_token)
            except BaseException as exc:  # shown in the dialog, never raised into the app
                outcome["error"] = exc
            finally:
                finished.set()

        threading.Thread(target=call, name="rvlab-derive-checks", daemon=True).start()
        while not finished.wait(DERIVE_POLL_S):
            if worker.is_cancelled:
                return
        self.post_message(ChecksDerived(generation, outcome.get("derived"), outcome.get("error")))

    def on_derive_progress(self, message: DeriveProgress) -> None:
        if message.generation == self._generation and self.deriving:
            self._say(Text(f"asking the model ({self.context.model}) for checks… {message.chars} characters so far",
                           style="bold italic"))

    def on_checks_derived(self, message: ChecksDerived) -> None:
        if message.generation != self._generation:
            return
        text, self.deriving = self.deriving, ""
        derived = message.derived
        if derived is None:
            error = message.error
            self._show_review(Derived(text, None, [f"{type(error).__name__}: {error}"], "none"), failed="error")
            return
        self._show_review(derived, failed="" if derived.proposal is not None else "problems")

    def _show_review(self, derived: Derived, failed: str) -> None:
        self.derived = derived
        self._warned = []
        self.proposal = derived.proposal or critic_only_task(derived.text, self.context.completed)
        self.checks_editor.set_checks(self.proposal.get("checks") or [])
        self.query_one("#task-review").display = True
        self._show_summary()
        if failed:
            why = ("the model could not be asked" if failed == "error" else
                   "the model gave no valid checks" if derived.origin == "llm" else
                   "the task JSON does not validate" if derived.origin == "given" else
                   "the derived checks do not fit this scene")
            lines = Text(f"✗ {why}:\n", style="bold red")
            for p in derived.problems[:6]:
                lines.append(f"  {p}\n", style="red")
            lines.append("Write checks below, or use it as it is (critic-only).", style="yellow")
            self._say(lines)
        else:
            self._say(Text("Check the checks below; edit them if they are not what you meant. Enter or ctrl+s "
                           "uses the task.", style="green"))

    def _show_summary(self) -> None:
        p = self.proposal or {}
        text = Text()
        text.append(str(p.get("name", "?")), style="bold")
        text.append(f"   difficulty {p.get('difficulty', '?')}\n", style="dim")
        origin = str(p.get("checks_origin", "none"))
        if p.get("checks"):
            label = ORIGIN_TEXT.get(origin, origin)
            if origin == "llm" and self.context.model:
                asks = self.derived.llm_calls if self.derived is not None else 0
                label += f" ({self.context.model}" + (f", {asks} asks" if asks > 1 else "") + ")"
            text.append(label, style="cyan")
        else:
            text.append(CRITIC_ONLY, style="bold yellow")
        self.query_one("#task-summary", Static).update(text)

    # -- using it -----------------------------------------------------------------------------------------------

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        if event.button.id == "use":
            self.action_use()
        else:
            self.dismiss(None)

    def action_use(self) -> None:
        if self.deriving:
            self._say(Text("still deriving the checks; wait for them (Escape cancels)", style="yellow"))
            return
        if self.derived is None or self.proposal is None:
            text = self.query_one("#task-text", Input).value.strip()
            if text:
                self.derive(text)
            else:
                self._say("✗ type a task first", "red")
            return
        editor = self.checks_editor
        checks, problems = editor.validate()
        checks = to_dicts(checks) if checks is not None else None  # typed checks; the dialog's result is a dict
        if checks is None:
            self._say(Text("✗ the checks do not validate (problems below); fix them or empty them for a "
                           "critic-only task. Your text is kept.", style="red"))
            return
        origin = str(self.proposal.get("checks_origin", "none"))
        if editor.edited:
            origin = "given"
        proposal = dict(self.proposal, checks=checks, source="user", checks_origin=origin if checks else "none")
        objections = (proposal_objections(proposal, self.observation, self.context.completed, require_checks=False)
                      if checks else [])
        if objections and objections != self._warned:
            self._warned = objections
            editor.show_objections(objections)
            self._say(Text("⚠ the curriculum's validation objects (below); ctrl+s again to use it anyway",
                           style="yellow"))
            return
        self.dismiss(proposal)
