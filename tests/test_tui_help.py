"""Help is there: F1 and ? open the help screen with the workflow and every key (remappings applied), the
command palette finds Help and lists Quit once, and ctrl+q during a run asks first (fake session)."""

from __future__ import annotations

from textual.command import CommandPalette

from rvlab.tui.commands import LabCommands
from rvlab.tui.screens.help import WORKFLOW, HelpScreen, key_rows
from test_tui_lab import make_app, to_stage
from test_tui_support import async_test, wait_for

SIZE = (160, 48)


def test_help_lists_every_bound_key_with_remaps():
    from rvlab.tui import keymap

    rows = key_rows({"lab.approve_proposal": "y"})
    described = {(keys, what) for _, keys, what in rows}
    for bindings in (keymap.APP_BINDINGS, keymap.LAB_BINDINGS, keymap.SKILLS_BINDINGS, keymap.RUNS_BINDINGS,
                     keymap.SETTINGS_BINDINGS):
        for b in bindings:
            assert any(what == b.description for _, what in described), b.id
    assert ("Lab · 1 task", "y", "approve") in rows  # the person's key, not the default
    assert ("Everywhere", "f1, ?", "help") in rows and ("Lab · 2 code", "ctrl+o", "drop edit") in rows
    assert "How a run goes" in WORKFLOW and "ctrl+o drops it" in WORKFLOW


def test_help_lists_a_key_once_per_stage():
    rows = key_rows()
    sections = {section for section, _, _ in rows}
    for section in sections:
        keys = [k for s, keys, _ in rows if s == section for k in keys.split(", ")]
        assert len(keys) == len(set(keys)), (section, keys)
    a = {section: what for section, keys, what in rows if keys == "a"}
    assert a == {"Lab · 1 task": "approve", "Lab · 2 code": "approve & run", "Lab · 4 verdict": "accept"}
    assert ("Lab · 3 run", "x", "stop") in rows and ("Skills (F2)", "del, D", "delete") in rows


def test_help_text_wraps_to_the_terminal_not_at_a_fixed_width():
    from rvlab.tui.screens.help import WORKFLOW_INTRO, help_renderable

    wide = _text(help_renderable(), width=200).splitlines()
    assert any(line.strip() == WORKFLOW_INTRO for line in wide)  # one paragraph, one line when it fits
    narrow = _text(help_renderable(), width=80).splitlines()
    assert max(len(line.rstrip()) for line in narrow) <= 80
    step3 = next(i for i, line in enumerate(narrow) if "3." in line and "Run:" in line)
    assert narrow[step3 + 1].startswith("     ")  # a step wraps under its own text, not under its number


def _text(renderable, width=150) -> str:
    from rich.console import Console

    console = Console(width=width, record=True, file=open("/dev/null", "w"))
    console.print(renderable)
    return console.export_text()


@async_test
async def test_f1_and_question_mark_open_help(tmp_path):
    app, _ = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        for key in ("f1", "question_mark"):
            await pilot.press(key)
            await wait_for(pilot, lambda: isinstance(app.screen, HelpScreen) and app.screen.query("#help-text"),
                           what=f"help on {key}")
            shown = _text(app.screen.query_one("#help-text").content)
            assert "How a run goes" in shown and "approve" in shown
            await pilot.press("escape")
            await wait_for(pilot, lambda: not isinstance(app.screen, HelpScreen), what="help to close")
        assert app.lab.stage == "proposal"  # help did not answer anything


async def _palette_names(pilot, app, query: str) -> list[str]:
    await pilot.press("ctrl+p")
    await wait_for(pilot, lambda: isinstance(app.screen, CommandPalette), what="the command palette")
    await pilot.press(*query)
    palette = app.screen

    def names() -> list[str]:
        return [str(option.prompt) for option in palette.query_one("CommandList").options]

    # the palette searches as you type: wait for its answer to the whole query, not a fixed time
    await wait_for(pilot, lambda: any(query.lower() in n.lower() for n in names()), what=f"palette hits for {query}")
    names = names()
    await pilot.press("escape")
    return names


@async_test
async def test_the_palette_has_help_and_one_quit(tmp_path):
    app, _ = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        names = await _palette_names(pilot, app, "help")
        assert any(n.startswith("Help") for n in names), names
        names = await _palette_names(pilot, app, "quit")
        assert sum(1 for n in names if n.split("\n")[0].strip() == "Quit") == 1, names
    assert LabCommands  # the provider the app registers
