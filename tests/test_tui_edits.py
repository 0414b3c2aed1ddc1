"""A person's edit is never discarded: an edit the loop's validation refuses comes back to the editor, at the
line of the problem, and stays until the person fixes it or drops it (fake session, as the real loop's protocol:
the real loop's side is covered in test_tui_real and test_loop_edits)."""

from __future__ import annotations

import pytest

from rvlab.approval import CodeDecision
from rvlab.tui.screens.dialogs import ConfirmModal
from test_tui_lab import make_app, to_stage
from test_tui_support import CODE, async_test, wait_for

SIZE = (160, 48)
BROKEN_LINE = "    if True"  # line 6 of the edited module: a syntax error


async def type_edit(pilot, app, text: str, row: int, *then: str) -> None:
    """Approve the task, type `text` as a new line at `row` of the code, then press `then`."""
    await to_stage(pilot, app, "proposal")
    await pilot.press("a")
    await to_stage(pilot, app, "code")
    await pilot.press("e")
    app.lab.code.editor.move_cursor((row, 0))
    await pilot.press(*text, "enter", *then)


async def type_broken_edit(pilot, app):
    await type_edit(pilot, app, BROKEN_LINE, 5, "ctrl+r")
    await wait_for(pilot, lambda: app.lab.refused_edit is not None and app.lab.stage == "code", what="the edit back")


@async_test
async def test_a_refused_edit_stays_in_the_editor_at_the_line_until_fixed(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        lab = app.lab
        await type_broken_edit(pilot, app)
        assert BROKEN_LINE in lab.code.code and lab.code.attempt == 1  # the edit is kept, same attempt
        assert app.focused is lab.code.editor and lab.code.editable
        selection = lab.code.editor.selection
        assert selection.start == (5, 0) and selection.end == (5, len(BROKEN_LINE))  # line 6, selected
        problems = str(lab.code.query_one("#problems").render())
        assert "syntax error at line 6" in problems
        assert "did not validate" in lab.status.text and "ctrl+o" in lab.status.text
        assert "problem is at line 6" in "\n".join(lab.log_view.lines_text)
        assert factory.made[-1].loop.ran_code == []  # nothing ran
        # approving the same text again is refused in the lab, not sent for the planner to replace
        sent = len(factory.made[-1].loop.decisions)
        await pilot.press("ctrl+r")
        await pilot.pause()
        assert len(factory.made[-1].loop.decisions) == sent and lab.stage == "code"
        assert any(n.title == "not run" for n in app._notifications)
        # typing over the selected line fixes it; the fixed edit runs
        await pilot.press(*"    robot.log('fixed')")
        await pilot.press("ctrl+r")
        await to_stage(pilot, app, "verdict")
        ran = factory.made[-1].loop.ran_code
        assert len(ran) == 1 and "robot.log('fixed')" in ran[0] and BROKEN_LINE not in ran[0]
        assert lab.refused_edit is None


@async_test
async def test_dropping_a_refused_edit_runs_the_planner_code(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        lab = app.lab
        await type_broken_edit(pilot, app)
        await pilot.press("ctrl+o")
        assert lab.code.code == CODE and lab.refused_edit is None
        assert "you dropped your edit" in "\n".join(lab.log_view.lines_text)
        await pilot.press("ctrl+r")
        await to_stage(pilot, app, "verdict")
        assert factory.made[-1].loop.ran_code == [CODE]
        assert factory.made[-1].loop.decisions[-1] == CodeDecision("approve", code=None)


async def type_unsent_edit(pilot, app, text="    robot.log('mine')"):
    """Approve the task, edit the code and leave the editor (Esc) without running it."""
    await type_edit(pilot, app, text, 4, "escape")
    assert app.focused is None and text in app.lab.code.code
    return app.lab.code.code


def kept_edits(factory):
    folder = factory.made[-1].recorder.dir / "edits"
    return sorted(folder.glob("*.py")) if folder.is_dir() else []


@pytest.mark.parametrize("key, decision", [("g", CodeDecision("regenerate")), ("s", CodeDecision("skip"))])
@async_test
async def test_regenerate_or_skip_asks_before_dropping_an_unsent_edit(tmp_path, key, decision):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        edit = await type_unsent_edit(pilot, app)
        sent = len(factory.made[-1].loop.decisions)
        await pilot.press(key)
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the question")
        assert "has not run" in app.screen.question
        await pilot.press("n")  # no: the edit stays, nothing is sent
        await wait_for(pilot, lambda: not isinstance(app.screen, ConfirmModal), what="the question to close")
        assert app.lab.code.code == edit and app.lab.stage == "code"
        assert len(factory.made[-1].loop.decisions) == sent and kept_edits(factory) == []
        await pilot.press(key)
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the question")
        await pilot.press("y")
        await wait_for(pilot, lambda: len(factory.made[-1].loop.decisions) > sent, what="the decision")
        assert factory.made[-1].loop.decisions[sent] == decision
        kept = kept_edits(factory)
        assert [p.name for p in kept] == ["000-1.py"] and kept[0].read_text() == edit
        assert f"your edit is kept in {kept[0]}" in "\n".join(app.lab.log_view.lines_text)


@async_test
async def test_regenerate_without_an_edit_asks_nothing(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        await pilot.press("a")
        await to_stage(pilot, app, "code")
        await pilot.press("g")
        await wait_for(pilot, lambda: len(factory.made[-1].loop.decisions) == 2, what="the regenerate decision")
        assert factory.made[-1].loop.decisions[1] == CodeDecision("regenerate")
        assert not isinstance(app.screen, ConfirmModal) and kept_edits(factory) == []


@async_test
async def test_cancelling_the_run_keeps_an_unsent_edit(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        edit = await type_unsent_edit(pilot, app)
        await pilot.press("X")
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the question")
        assert "unsent code edit is kept" in app.screen.question
        await pilot.press("y")
        await wait_for(pilot, lambda: not app.loop_running, what="the run to end")
        kept = kept_edits(factory)
        assert len(kept) == 1 and kept[0].read_text() == edit
