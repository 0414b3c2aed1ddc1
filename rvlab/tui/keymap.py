"""Every key binding of the lab in one place, each with an id so a person can remap it.

Remap in `<config dir>/keymap.toml` (next to rvlab.toml), e.g. `"lab.approve_proposal" = "y"`; values are
Textual key names, comma-separated for several keys. Several actions share a key (`a` approves a proposal,
approves-and-runs code, accepts a verdict): the screen enables only the one valid now, and the footer shows it.
The help screen (F1, `rvlab.tui.screens.help`) lists these tables, remappings applied.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from textual.binding import Binding

APP_BINDINGS = [
    Binding("f1,question_mark", "help", "help", id="app.help"),
    Binding("f5", "show_mode('lab')", "lab", id="app.lab", show=False),  # also esc on every other screen
    Binding("f2", "show_mode('skills')", "skills", id="app.skills"),
    Binding("f3", "show_mode('runs')", "runs", id="app.runs"),
    Binding("f4", "show_mode('settings')", "settings", id="app.settings"),
    Binding("ctrl+n", "new_run", "new run", id="app.new_run"),
    Binding("ctrl+q", "quit", "quit", id="app.quit", priority=True),
]

LAB_BINDINGS = [
    # proposal
    Binding("a", "approve_proposal", "approve", id="lab.approve_proposal"),
    Binding("e", "edit_proposal", "edit", id="lab.edit_proposal"),
    Binding("t", "own_task", "type your task", id="lab.own_task"),
    # code
    Binding("a", "approve_code", "approve & run", id="lab.approve_code"),
    Binding("ctrl+r", "run_code", "run", id="lab.run_code", priority=True),
    Binding("e", "edit_code", "edit code", id="lab.edit_code"),
    Binding("d", "diff", "diff", id="lab.diff"),
    Binding("ctrl+o", "drop_edit", "drop edit", id="lab.drop_edit", priority=True),
    # proposal and code
    Binding("g", "regenerate", "regenerate", id="lab.regenerate"),
    Binding("s", "skip", "skip", id="lab.skip"),
    # execution
    Binding("x", "stop", "stop", id="lab.stop"),
    # verdict
    Binding("a", "accept", "accept", id="lab.accept"),
    Binding("j", "reject", "reject", id="lab.reject"),
    Binding("o", "override", "override", id="lab.override"),
    Binding("r", "retry", "retry w/ reflection", id="lab.retry"),
    Binding("v", "store_skill", "store…", id="lab.store"),
    Binding("c", "ask_critic", "ask critic", id="lab.ask_critic"),
    # the whole run
    Binding("X", "cancel_run", "cancel run", id="lab.cancel_run"),
]

SKILLS_BINDINGS = [
    Binding("slash", "focus_search", "search", id="skills.search"),
    Binding("f", "focus_filter", "filter", id="skills.filter"),
    Binding("s", "sort", "sort", id="skills.sort"),
    Binding("escape", "back", "back", id="skills.back"),
    Binding("r", "reverify", "re-verify", id="skills.reverify"),
    Binding("delete", "delete", "delete", id="skills.delete"),
    Binding("D", "delete", "delete", id="skills.delete_d", show=False),
    Binding("x", "export", "export", id="skills.export"),
    Binding("ctrl+l", "reload", "reload", id="skills.reload"),
]

RUNS_BINDINGS = [
    Binding("escape", "back", "back", id="runs.back"),
    Binding("enter", "open_attempt", "open attempt", id="runs.open", show=False),
    Binding("o", "open_attempt", "open attempt", id="runs.open_o"),
    Binding("f", "focus_filter", "filter", id="runs.filter"),
    Binding("s", "sort", "sort", id="runs.sort"),
    Binding("ctrl+l", "reload", "reload", id="runs.reload"),
]

SETTINGS_BINDINGS = [
    Binding("escape", "back", "back", id="settings.back"),
    Binding("slash", "focus_filter", "filter", id="settings.filter"),
    Binding("ctrl+s", "apply", "apply", id="settings.apply", priority=True),
    Binding("ctrl+w", "save", "save to rvlab.toml", id="settings.save", priority=True),
    Binding("ctrl+l", "list_models", "list models", id="settings.models"),
]


FOOTER_FIRST = ("help", "quit")
"""Keys the footer always keeps: the way to every other key (F1) and the way out (ctrl+q)."""
FOOTER_LATER = ("stop", "command_palette", "back", "cancel_run", "new_run", "show_mode('skills')",
                "show_mode('runs')", "show_mode('settings')")
"""Keys the footer drops first when it is short of room, last-listed first; a screen's own keys for the
stage (approve, edit, search...) rank between these and FOOTER_FIRST."""
PALETTE_RANK = 2 + FOOTER_LATER.index("command_palette")


def footer_rank(action: str) -> int:
    """The footer's rank of a binding's action: lower is kept first (see `widgets.footer.LabFooter`)."""
    if action in FOOTER_FIRST:
        return 0
    if action in FOOTER_LATER:
        return 2 + FOOTER_LATER.index(action)
    return 1


def load_keymap(path: Path) -> dict[str, str]:
    """User remappings from a TOML file of `binding id = "keys"`; a missing or bad file means none."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        return {}
    return {str(k): str(v) for k, v in data.items() if isinstance(v, str)}
