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
        await _painted(app)

    return run_before


@pytest.mark.parametrize("size", sorted(SIZES))
def test_lab_waiting_for_the_proposal(snap_compare, tmp_path, size):
    app, _ = make_app(tmp_path)
    assert snap_compare(app, terminal_size=SIZES[size], run_before=_waiting_for_the_proposal(app))


async def _painted(app) -> None:
    """Until the screen has been drawn with everything laid out so far (a screenshot taken sooner, on a
    loaded machine, caught the help's scrollbar before its text was laid out)."""
    painted = asyncio.Event()
    app.screen.call_after_refresh(painted.set)
    await asyncio.wait_for(painted.wait(), 10)


def _help_open(app):
    async def run_before(pilot) -> None:
        from rvlab.tui.screens.help import HelpScreen

        await wait_for(pilot, lambda: "ctrl+n" in app.lab.status.text, 10, what="the idle lab")
        await pilot.press("f1")
        await wait_for(pilot, lambda: isinstance(app.screen, HelpScreen) and app.screen.query("#help-text")
                       and app.screen.query_one("#help-text").size.height > 0, 10, what="the help laid out")
        await pilot.wait_for_scheduled_animations()
        await _painted(app)

    return run_before


@pytest.mark.parametrize("size", sorted(SIZES))
def test_help_screen(snap_compare, tmp_path, size):
    app, _ = make_app(tmp_path, autostart=False)
    assert snap_compare(app, terminal_size=SIZES[size], run_before=_help_open(app))
