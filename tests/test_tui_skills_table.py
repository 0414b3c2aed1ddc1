"""The Skills screen's table: success as successes of uses and a rate, and the selection kept after a reload
(as every action reloads: re-verify, delete, export, a stored skill) (fake session)."""

from __future__ import annotations

import pytest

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


async def _skills_with_uses(pilot, app, factory):
    await to_stage(pilot, app, "proposal")
    library = factory.made[-1].library
    library.records["stack_two_cubes_on_each_other"] = FakeRecord(
        "stack_two_cubes_on_each_other", 3, "Stack cube a on cube b, checking the result with the measured tops.",
        ["stack", "tower", "compose", "verified"], uses=7, successes=5)
    library.records["place_cube"] = FakeRecord("place_cube", 1, "Place a cube.", ["place"], uses=2, successes=2)
    await pilot.press("f2")
    table = app.screen.query_one(SkillTable)
    await wait_for(pilot, lambda: len(table.refs) == 3 and table.size.width, what="the skills")
    return table


def _columns_in_view(table) -> list[str]:
    """The columns whose whole width is inside the table (no horizontal scrolling)."""
    shown, x = [], 0
    for column in table.ordered_columns:
        x += column.get_render_width(table)
        if x <= table.scrollable_content_region.width:
            shown.append(str(column.key.value))
    return shown


@pytest.mark.parametrize("size", [(160, 48), (80, 24)])
@async_test
async def test_uses_success_and_tags_are_in_view(tmp_path, size):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=size) as pilot:
        table = await _skills_with_uses(pilot, app, factory)
        assert {"name", "v", "uses", "success", "tags"} <= set(_columns_in_view(table))
        row = [getattr(c, "plain", c) for c in table.get_row("stack_two_cubes_on_each_other@3")]
        assert "7" in row and "5/7 71%" in row and any("stack, tower" in str(c) for c in row)


@async_test
async def test_skills_sort_by_key_and_header_and_filter_by_words(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        table = await _skills_with_uses(pilot, app, factory)
        status = app.screen.query_one("#skills-status")
        table.focus()
        await pilot.press("s")  # by uses, most first
        assert table.refs == ["stack_two_cubes_on_each_other@3", "place_cube@1", "pick_and_place_cube@1"]
        assert "sorted by uses ↓" in str(status.render())
        await pilot.press("s")  # by success rate; a skill never used has none and goes last
        assert table.refs == ["place_cube@1", "stack_two_cubes_on_each_other@3", "pick_and_place_cube@1"]
        await pilot.click(SkillTable, offset=(2, 0))  # the "name" header
        assert table.refs == ["pick_and_place_cube@1", "place_cube@1", "stack_two_cubes_on_each_other@3"]
        await pilot.click(SkillTable, offset=(2, 0))  # again: the other way
        assert table.refs[0] == "stack_two_cubes_on_each_other@3"
        await pilot.press("f")
        assert app.focused.id == "skills-filter"
        await pilot.press(*"tower")  # a tag
        assert table.refs == ["stack_two_cubes_on_each_other@3"]
        assert "filter “tower”: 1 of 3" in str(status.render())
        await pilot.press("escape")  # clears the filter, stays on the screen
        assert len(table.refs) == 3 and app.current_mode == "skills"
