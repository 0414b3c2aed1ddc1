"""Help (F1 or ?): the workflow of a run and every key, as bound now.

The key tables are built from `rvlab.tui.keymap` and the person's remappings (keymap.toml), so they cannot
drift from what the keys do.
"""

from __future__ import annotations

from typing import Any

from rich.console import Group
from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Label, Static

from rvlab.tui import keymap

WORKFLOW_INTRO = ("How a run goes. The loop asks you at four points; the status line at the top says which one, "
                  "and the footer shows the keys valid now (those that fit; F1 lists them all).")
WORKFLOW_STEPS = [
    "Task: the curriculum proposes a task with its checks. a approves, e edits it, t types your own task (its "
    "checks are derived and shown before anything runs), g asks for another, s skips it.",
    "Code: the planner writes a skill. a runs it in the sandbox, e edits it (esc leaves the editor, ctrl+r runs "
    "from inside), d shows the diff with the previous attempt. An edit that does not validate comes back to you "
    "at the line of the problem: fix it, or ctrl+o drops it for the planner's code. An edit that has not run is "
    "never dropped silently: g, s and X ask first and keep a copy in the run directory (edits/).",
    "Run: the world view and the object table follow the robot; x stops the attempt and restores the world (a "
    "stopped attempt is not judged).",
    "Verdict: the checks judge the attempt, and the LLM critic where its answer can decide (loop.critic); c asks "
    "the critic anyway. a accepts, j rejects, o overrides, r retries with a reflection, v stores the skill "
    "(overriding a failure).",
    "Store: name and describe the verified skill; ctrl+s stores it in the library, esc skips.",
]
WORKFLOW_END = ("ctrl+n starts a new run, X cancels the run (the world is restored), ctrl+q quits (both ask first "
                "while a run is going), esc on the other screens comes back to the lab. ctrl+p opens the command "
                "palette: every action valid now, by name. Remap any key in keymap.toml next to rvlab.toml (e.g. "
                '"lab.approve_proposal" = "y").')
WORKFLOW = "\n\n".join([WORKFLOW_INTRO, "\n".join(f"{i}. {step}" for i, step in enumerate(WORKFLOW_STEPS, 1)),
                         WORKFLOW_END])
"""The workflow as plain text. Written as paragraphs, never wrapped by hand: the help screen wraps them to the
terminal's width (a text wrapped at 110 columns broke every line in two at 80)."""

LAB_STAGES: list[tuple[str, str]] = [
    ("Lab · 1 task", "proposal"), ("Lab · 2 code", "code"), ("Lab · 3 run", "run"),
    ("Lab · 4 verdict", "verdict"), ("Lab · any time", "any"),
]
"""The lab's keys by the stage they work in: one key does one thing per stage (`a` approves a task, runs the
code, accepts a verdict), so each stage lists it once."""
OTHER_STAGES = {"drop_edit": {"code"}, "diff": {"code"}, "stop": {"run"}}


def stages_of(action: str) -> set[str]:
    """The stages a lab action works in (`LabScreen.check_action`'s table), "any" for the rest."""
    from rvlab.tui.screens.lab import STAGE_ACTIONS

    return set(STAGE_ACTIONS.get(action) or OTHER_STAGES.get(action) or {"any"})


SECTIONS: list[tuple[str, list[Binding]]] = [
    ("Everywhere", keymap.APP_BINDINGS),
    *[(title, [b for b in keymap.LAB_BINDINGS if stage in stages_of(b.action)]) for title, stage in LAB_STAGES],
    ("Skills (F2)", keymap.SKILLS_BINDINGS), ("Runs (F3)", keymap.RUNS_BINDINGS),
    ("Settings (F4)", keymap.SETTINGS_BINDINGS),
]


def key_name(keys: str) -> str:
    names = {"slash": "/", "question_mark": "?", "delete": "del", "escape": "esc"}
    return ", ".join(names.get(k.strip(), k.strip()) for k in keys.split(","))


def key_rows(remapped: dict[str, str] | None = None) -> list[tuple[str, str, str]]:
    """(section, keys, what it does) for every described binding, the person's remappings applied; bindings
    of one section that do the same thing are one row (`del, D  delete`)."""
    remapped = remapped or {}
    keys_for: dict[tuple[str, str], list[str]] = {}
    for title, bindings in SECTIONS:
        for b in bindings:
            if not b.description:
                continue
            keys = keys_for.setdefault((title, b.description), [])
            name = key_name(remapped.get(b.id or "", b.key))
            if name not in keys:
                keys.append(name)
    return [(title, ", ".join(keys), description) for (title, description), keys in keys_for.items()]


def workflow_renderable() -> Group:
    """The workflow, wrapped to the screen: numbered steps with a hanging indent."""
    steps = Table(show_header=False, box=None, padding=(0, 1, 0, 1))
    steps.add_column(no_wrap=True, justify="right")
    steps.add_column(ratio=1)
    for i, step in enumerate(WORKFLOW_STEPS, 1):
        steps.add_row(f"{i}.", step)
    return Group(Text(WORKFLOW_INTRO), Text(""), steps, Text(""), Text(WORKFLOW_END), Text(""))


def help_renderable(remapped: dict[str, str] | None = None) -> Group:
    """Rich text, not Markdown: Textual's Markdown widget took 18 s to lay this out on a loaded 2-core box."""
    tables = []
    rows = key_rows(remapped)
    for title, _ in SECTIONS:
        table = Table(title=title, title_justify="left", title_style="bold", show_header=False, box=None,
                      padding=(0, 2, 0, 0), min_width=len(title) + 2)
        table.add_column(style="bold cyan", no_wrap=True)
        table.add_column()
        for section, keys, description in rows:
            if section == title:
                table.add_row(keys, description)
        tables.append(table)
    return Group(workflow_renderable(), Text("Keys", style="bold"), *tables)


class HelpScreen(ModalScreen[None]):
    BINDINGS = [Binding("escape,f1,question_mark,q", "dismiss", "close", show=True)]

    def __init__(self) -> None:
        super().__init__(classes="dialog")

    def compose(self) -> ComposeResult:
        app: Any = self.app
        with Vertical(classes="dialog-box -full", id="help-box"):
            yield Label("rvlab lab: help (esc closes)", classes="dialog-title")
            with VerticalScroll(id="help-scroll"):
                yield Static(help_renderable(dict(getattr(app, "_keymap", None) or {})), id="help-text")
