"""A person's edit is never discarded: an edit the loop's validation refuses comes back to the editor, at the
line of the problem, and stays until the person fixes it or drops it (fake session, as the real loop's protocol:
the real loop's side is covered in test_tui_real and test_loop_edits)."""

from __future__ import annotations

from rvlab.approval import CodeDecision
from test_tui_lab import make_app, to_stage
from test_tui_support import CODE, async_test, wait_for

SIZE = (160, 48)
BROKEN_LINE = "    if True"  # line 6 of the edited module: a syntax error


async def type_broken_edit(pilot, app):
    lab = app.lab
    await to_stage(pilot, app, "proposal")
    await pilot.press("a")
    await to_stage(pilot, app, "code")
    await pilot.press("e")
    lab.code.editor.move_cursor((5, 0))
    await pilot.press(*BROKEN_LINE, "enter")
    await pilot.press("ctrl+r")
    await wait_for(pilot, lambda: lab.refused_edit is not None and lab.stage == "code", what="the edit back")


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
