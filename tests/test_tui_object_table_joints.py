"""The lab's object table shows a drawer's and a lid's joint state, and nothing more for scenes without them."""

import asyncio

from textual.app import App, ComposeResult
from textual.widgets import Static

from rvlab.sim.world import World
from rvlab.tui.widgets.object_table import ObjectTable


class _Host(App):
    def compose(self) -> ComposeResult:
        yield ObjectTable(id="table")


def _gripper_text(obs: dict) -> str:
    async def go() -> str:
        app = _Host()
        async with app.run_test() as pilot:
            app.query_one(ObjectTable).update_observation(obs)
            await pilot.pause()
            return str(app.query_one("#gripper", Static).render())
    return asyncio.run(go())


def test_joint_states_are_listed_under_the_gripper_line():
    with World("workshop") as world:
        obs = world.observation()
    obs["articulated"]["drawer"].update(open_fraction=0.75, joint_position=0.075)
    text = _gripper_text(obs)
    assert "drawer 75% open, joint +0.075" in text and "chest 0% open" in text
    with World("tabletop") as world:
        assert "open," not in _gripper_text(world.observation())
