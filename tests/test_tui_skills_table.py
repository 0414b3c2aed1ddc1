"""The Skills screen's table: success as successes of uses and a rate, and the selection kept after a reload
(as every action reloads: re-verify, delete, export, a stored skill) (fake session)."""

from __future__ import annotations

from rvlab.tui.widgets.skill_table import SkillTable, success_text
from test_tui_lab import make_app, to_stage
from test_tui_support import FakeRecord, async_test, wait_for

SIZE = (160, 48)


def test_success_text():
    assert success_text(0, 0).plain == "–"
    assert success_text(4, 3).plain == "3/4 75%"


@async_test
async def test_the_selection_survives_a_reload(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        library = factory.made[-1].library
        library.records["place_cube"] = FakeRecord("place_cube", 2, "Place a cube.", uses=4, successes=3)
        library.records["stack_cubes"] = FakeRecord("stack_cubes", 1, "Stack two cubes.")
        await pilot.press("f2")
        table = app.screen.query_one(SkillTable)
        await wait_for(pilot, lambda: len(table.refs) == 3, what="the skills")
        table.move_cursor(row=table.refs.index("place_cube@2"))
        assert table.selected_ref == "place_cube@2"
        row = table.get_row("place_cube@2")
        assert "3/4 75%" in [getattr(c, "plain", c) for c in row]
        del library.records["stack_cubes"]  # another action changed the library
        app.screen.reload()
        await wait_for(pilot, lambda: len(table.refs) == 2, what="the reload")
        assert table.selected_ref == "place_cube@2"


def test_a_search_says_when_it_lists_the_whole_library():
    from rvlab.tui.screens.skills import search_status

    assert search_status(6, 6, "stack", k=10).startswith("all 6 skills")  # every skill ranked: no "6 match"
    assert search_status(10, 10, "stack", k=10).startswith("the 10 skills closest")
    assert search_status(0, 0, "stack", k=10).startswith("no skills")
