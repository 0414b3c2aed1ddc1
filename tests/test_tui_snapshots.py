"""The lab laid out at 160x48 and 80x24, compared with stored SVG snapshots (pytest-textual-snapshot): the
object table's z column, the status line and the footer are drawn whole. Deterministic: the fake session
(scripted stand-in backend), the fixed observation of test_tui_support, log time stamps pinned, no renderer.
Update the snapshots after a deliberate layout change with `pytest tests/test_tui_snapshots.py --snapshot-update`
and look at them (tests/__snapshots__/)."""

from __future__ import annotations

import asyncio

import pytest
from textual.widgets._footer import FooterKey

from rvlab.tui.widgets.robot_log import RobotLog
from test_tui_lab import make_app
from test_tui_support import OBS, wait_for

pytest.importorskip("pytest_textual_snapshot")

SIZES = {"wide": (160, 48), "narrow": (80, 24)}


@pytest.fixture(autouse=True)
def _pinned_clock(monkeypatch):
    monkeypatch.setattr(RobotLog, "clock", staticmethod(lambda: "12:00:00 "))


def _waiting_for_the_proposal(app):
    async def run_before(pilot) -> None:
        await wait_for(pilot, lambda: app.lab.stage == "proposal", 30, what="the proposal")
        app.lab.handle_frame(OBS, None)
        table = app.lab.objects.query_one("#objects-table")
        await wait_for(pilot, lambda: table.row_count == len(OBS["objects"]), 10, what="the object rows")
        await wait_for(pilot, lambda: "waiting for you" in app.lab.status.text, 10, what="the status line")
        # the footer is recomposed after the bindings change: wait for the stage's keys in it, then for idle
        await wait_for(pilot, lambda: any(k.description == "approve" for k in app.lab.query(FooterKey)), 10,
                       what="the footer's keys")
        await pilot.wait_for_scheduled_animations()
        painted = asyncio.Event()
        app.screen.call_after_refresh(painted.set)  # runs once the screen has been drawn with all of the above
        await asyncio.wait_for(painted.wait(), 10)

    return run_before


@pytest.mark.parametrize("size", sorted(SIZES))
def test_lab_waiting_for_the_proposal(snap_compare, tmp_path, size):
    app, _ = make_app(tmp_path)
    assert snap_compare(app, terminal_size=SIZES[size], run_before=_waiting_for_the_proposal(app))


@pytest.mark.parametrize("size", sorted(SIZES))
def test_help_screen(snap_compare, tmp_path, size):
    app, _ = make_app(tmp_path, autostart=False)
    assert snap_compare(app, terminal_size=SIZES[size], press=["f1"])
