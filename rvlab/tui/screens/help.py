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

WORKFLOW = """\
How a run goes. The loop asks you at four points; the status line at the top says which one, and the
footer shows the keys valid now.

 1. Task: the curriculum proposes a task with its checks. a approves, e edits it, t types your own task
    (its checks are derived and shown before anything runs), g asks for another, s skips it.
 2. Code: the planner writes a skill. a runs it in the sandbox, e edits it (esc leaves the editor, ctrl+r
    runs from inside), d shows the diff with the previous attempt. An edit that does not validate comes
    back to you at the line of the problem: fix it, or ctrl+o drops it for the planner's code.
 3. Run: the world view and the object table follow the robot; x stops the attempt and restores the world
    (a stopped attempt is not judged).
 4. Verdict: the checks and the LLM critic judge the attempt. a accepts, j rejects, o overrides, r retries
    with a reflection, v stores the skill (overriding a failure).
 5. Store: name and describe the verified skill; ctrl+s stores it in the library, esc skips.

ctrl+n starts a new run, X cancels the run (the world is restored), ctrl+q quits (asking first while a run
is going), esc on the other screens comes back to the lab. ctrl+p opens the command palette: every action
valid now, by name. Remap any key in keymap.toml next to rvlab.toml (e.g. "lab.approve_proposal" = "y").
"""

SECTIONS: list[tuple[str, list[Binding]]] = [
    ("Everywhere", keymap.APP_BINDINGS), ("Lab", keymap.LAB_BINDINGS), ("Skills (F2)", keymap.SKILLS_BINDINGS),
    ("Runs (F3)", keymap.RUNS_BINDINGS), ("Settings (F4)", keymap.SETTINGS_BINDINGS),
]


def key_name(keys: str) -> str:
    names = {"slash": "/", "question_mark": "?", "delete": "del", "escape": "esc"}
    return ", ".join(names.get(k.strip(), k.strip()) for k in keys.split(","))


def key_rows(remapped: dict[str, str] | None = None) -> list[tuple[str, str, str]]:
    """(section, keys, what it does) for every described binding, the person's remappings applied."""
    remapped = remapped or {}
    rows: list[tuple[str, str, str]] = []
    for title, bindings in SECTIONS:
        for b in bindings:
            row = (title, key_name(remapped.get(b.id or "", b.key)), b.description)
            if b.description and row not in rows:
                rows.append(row)
    return rows


def help_renderable(remapped: dict[str, str] | None = None) -> Group:
    """Rich text, not Markdown: Textual's Markdown widget took 18 s to lay this out on a loaded 2-core box."""
    tables = []
    rows = key_rows(remapped)
    for title, _ in SECTIONS:
        table = Table(title=title, title_justify="left", show_header=False, box=None, padding=(0, 2, 0, 0))
        table.add_column(style="bold cyan", no_wrap=True)
        table.add_column()
        for section, keys, description in rows:
            if section == title:
                table.add_row(keys, description)
        tables.append(table)
    return Group(Text(WORKFLOW), Text("Keys", style="bold"), *tables)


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
