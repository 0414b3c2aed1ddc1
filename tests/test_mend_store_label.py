"""The store dialog's name label states the one skill-name rule (`rvlab.skillcode.SKILL_NAME_RULE`), the rule
its store button checks, not a looser wording of it."""

from __future__ import annotations

from test_tui_support import async_test

from rvlab.skillcode import SKILL_NAME_RULE


@async_test
async def test_the_store_dialog_labels_the_name_with_the_rule() -> None:
    from textual.app import App
    from textual.widgets import Label

    from rvlab.tui.screens.store import StoreModal

    app = App()
    async with app.run_test(size=(120, 40)) as pilot:
        modal = StoreModal("stack_two_cubes", "Stack cubes.", ["stack"])
        app.push_screen(modal)
        await pilot.pause()
        labels = [str(label.render()) for label in modal.query(Label)]
        assert f"name ({SKILL_NAME_RULE})" in labels
        assert not any("lower_case_with_underscores" in text for text in labels)
