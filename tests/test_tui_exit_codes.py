"""The lab's exit status: 0 for a normal quit, 1 when the lab is closed after an error ended its last run (a
session that could not start: a scene that does not load, an unexpected error; or a run an error stopped),
whether the person closes the dialog first or quits from it. Pilot tests against a fake session, and the real
`rvlab` in a tmux pane (the status its shell sees)."""

from __future__ import annotations

import json
import os
import shutil
import time

import pytest

from rvlab.config import Settings
from rvlab.tui.app import LabApp
from rvlab.tui.screens.dialogs import ConfirmModal, ProblemModal
from test_tui_support import async_test, fake_factory, wait_for

SIZE = (160, 48)


def make_app(tmp_path, factory, **kw):
    s = Settings()
    s.home = str(tmp_path / "home")
    s.llm.backend = "scripted"
    s.llm.ollama_host = "http://127.0.0.1:9"
    return LabApp(s, session_factory=factory, renderer=False, **kw)


def failing_factory(exc: BaseException):
    calls = []

    def factory(settings, emit, policy):
        calls.append(1)
        raise exc

    factory.calls = calls  # type: ignore[attr-defined]
    return factory


def scene_error():
    from rvlab.sim.scene import SceneError

    return SceneError("unknown scene 'nowhere'; scenes are: tabletop")


async def quit_lab(pilot, app):
    await app.run_action("quit")  # ctrl+q (pilot.press would wait for a screen that goes away)
    await wait_for(pilot, lambda: not app.is_running, what="the app to exit")


@async_test
async def test_a_normal_quit_before_any_session_exits_0(tmp_path):
    factory = fake_factory()
    app = make_app(tmp_path, factory, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.session is None and not app.loop_running
        await pilot.press("ctrl+q")
        await wait_for(pilot, lambda: not app.is_running, what="the app to exit")
    assert factory.made == [] and app.return_code == 0


@async_test
async def test_quitting_while_the_first_session_is_still_starting_exits_0(tmp_path):
    import threading

    release = threading.Event()
    good = fake_factory()

    def slow(settings, emit, policy):
        release.wait(10)
        return good(settings, emit, policy)

    app = make_app(tmp_path, slow)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: app.loop_running, what="the loop to start")
        await pilot.press("ctrl+q")  # a run is starting: the lab asks first
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the quit question")
        await app.run_action("quit")
        release.set()
        await wait_for(pilot, lambda: not app.is_running, timeout=20, what="the app to exit")
    assert app.return_code == 0


@async_test
async def test_a_session_built_after_the_lab_closed_runs_nothing_and_is_released(tmp_path, monkeypatch):
    # The lab stops waiting for a session still being built (SHUTDOWN_WAIT_S) and closes; the session the
    # factory returns afterwards must not start a run (it did: its events went to a record, and its attempts to
    # a world, that the shutdown then closed under it) and must be closed, since nothing else holds it.
    import threading

    import rvlab.tui.control as control

    monkeypatch.setattr(control, "SHUTDOWN_WAIT_S", 0.2)
    release = threading.Event()
    good = fake_factory()
    ran = []

    def slow(settings, emit, policy):
        release.wait(30)
        session = good(settings, emit, policy)
        session.loop.run = lambda n_tasks=None: ran.append(n_tasks) or {}
        return session

    app = make_app(tmp_path, slow)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: app.loop_running, what="the loop to start")
        await pilot.press("ctrl+q")
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the quit question")
        await app.run_action("quit")
        await wait_for(pilot, lambda: not app.is_running, timeout=30, what="the app to exit")
    assert app.return_code == 0 and good.made == []  # it closed while the session was still being built
    release.set()
    app._loop_thread.join(30)
    assert not app._loop_thread.is_alive()
    assert len(good.made) == 1 and good.made[0].closed and ran == []
    assert app.session is None


@pytest.mark.parametrize("how", ["close the dialog, then ctrl+q", "ctrl+q from the dialog"])
@async_test
async def test_quitting_after_a_scene_that_does_not_load_exits_1(tmp_path, how):
    factory = failing_factory(scene_error())
    app = make_app(tmp_path, factory)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ProblemModal), what="the problem dialog")
        assert app.screen.problem.title == "Scene problem" and app.session is None
        if how.startswith("close"):
            await pilot.press("escape")  # Close: the lab stays open, its status says what went wrong
            await wait_for(pilot, lambda: not isinstance(app.screen, ProblemModal), what="the dialog to close")
            assert app.is_running and "error" in app.lab.status.mode
            await pilot.press("ctrl+q")  # no run is going: no question
            await wait_for(pilot, lambda: not app.is_running, what="the app to exit")
        else:
            await quit_lab(pilot, app)
    assert app.return_code == 1


@async_test
async def test_quitting_after_an_unexpected_error_at_start_exits_1(tmp_path):
    app = make_app(tmp_path, failing_factory(RuntimeError("boom")))
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ProblemModal), what="the problem dialog")
        assert app.screen.problem.title == "Unexpected error"
        await pilot.press("escape")
        await wait_for(pilot, lambda: not isinstance(app.screen, ProblemModal), what="the dialog to close")
        await pilot.press("ctrl+q")
        await wait_for(pilot, lambda: not app.is_running, what="the app to exit")
    assert app.return_code == 1
    assert "RuntimeError: boom" in (tmp_path / "home" / "lab.log").read_text()


@async_test
async def test_quitting_after_an_error_stopped_the_run_exits_1(tmp_path):
    from rvlab.agents.llm.base import LLMError

    good = fake_factory()

    def factory(settings, emit, policy):
        session = good(settings, emit, policy)

        def run(n_tasks=None):
            raise LLMError("the model stopped answering", "check the LLM settings (F4)")

        session.loop.run = run
        return session

    app = make_app(tmp_path, factory)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ProblemModal), what="the problem dialog")
        assert app.session is not None
        await pilot.press("escape")
        await wait_for(pilot, lambda: not isinstance(app.screen, ProblemModal), what="the dialog to close")
        await pilot.press("ctrl+q")
        await wait_for(pilot, lambda: not app.is_running, what="the app to exit")
    assert app.wait_closed(10)  # the teardown finishes after the lab has gone
    assert app.return_code == 1 and good.made[-1].closed


@async_test
async def test_a_retry_that_starts_clears_the_error_and_quit_exits_0(tmp_path):
    good = fake_factory()
    calls = []

    def factory(settings, emit, policy):
        calls.append(1)
        if len(calls) == 1:
            raise scene_error()
        return good(settings, emit, policy)

    app = make_app(tmp_path, factory)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ProblemModal), what="the problem dialog")
        await pilot.press("enter")  # Retry (the first button, focused)
        await wait_for(pilot, lambda: app.lab.stage == "proposal", what="the first proposal")
        assert app.last_problem is None
        await pilot.press("ctrl+q")
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the quit question")
        await quit_lab(pilot, app)
    assert app.return_code == 0 and len(calls) == 2


# -- the real binary: the exit status its shell sees ---------------------------------------------------------------

TMUX = shutil.which("tmux")

# Deadlines, not expected times: each wait ends as soon as its text is on the screen (about a second each on an
# idle machine). On a loaded one (the suite beside other work) a new Python process needs tens of seconds to
# import Textual and draw, and as long again to exit after the lab closes: the lab first waits up to
# SHUTDOWN_WAIT_S for the session still being built, and the interpreter's teardown (its last garbage
# collection, with torch loaded by then) took 15 s of a 28 s close under load.
FIRST_SCREEN_S, EXIT_S = 120, 120


def _lab_in_tmux(tmp_path, args: str):
    from test_tui_tmux import Pane, rvlab_binary

    binary = rvlab_binary()
    if TMUX is None or not binary:
        pytest.skip("needs tmux and the rvlab command")
    pane = Pane(f"rvlab-exit-{os.getpid()}-{time.monotonic_ns()}")
    env = "RVLAB_CONFIG=/dev/null RVLAB_SIM__REALTIME=0 TERM=xterm-256color"
    command = (f"sh -c 'env -u COLUMNS -u LINES {env} {binary} --home {tmp_path / 'home'} --llm scripted {args} "
               f"; echo lab-exit-status=$?; sleep 60'")  # stderr stays the terminal: Textual draws on it
    pane.tmux("-f", "/dev/null", "new-session", "-d", "-s", "lab", "-x", "160", "-y", "48", command)
    return pane


def _close(pane) -> None:
    """Stop the private tmux server and remove its socket file (kill-server leaves it)."""
    from pathlib import Path

    pane.tmux("kill-server", check=False)
    socket = Path(os.environ.get("TMUX_TMPDIR", "/tmp")) / f"tmux-{os.getuid()}" / pane.socket
    socket.unlink(missing_ok=True)


@pytest.mark.timeout(420)  # generous deadlines (FIRST_SCREEN_S, EXIT_S): see above
def test_the_real_lab_exits_1_when_closed_after_a_scene_that_does_not_load(tmp_path):
    # a resumed run checks its own recorded settings, in the lab: here a scene that is not there
    run = tmp_path / "run"
    run.mkdir()
    (run / "settings.json").write_text(json.dumps({"settings": {
        "home": str(tmp_path / "home"), "llm": {"backend": "scripted"}, "sim": {"scene": "nowhere"}}}))
    pane = _lab_in_tmux(tmp_path, f"--resume {run}")
    try:
        pane.wait_for("Scene problem", FIRST_SCREEN_S + 60)
        pane.keys("Escape")  # Close the dialog, then quit
        deadline = time.monotonic() + 10
        while "fix: pick another scene" in pane.screen() and time.monotonic() < deadline:
            time.sleep(0.2)
        pane.keys("C-q")
        after = pane.wait_for("lab-exit-status=", EXIT_S)
        assert "lab-exit-status=1" in after
        assert "rvlab: Scene problem: unknown scene 'nowhere'" in after  # the why, once the lab has closed
        assert "Traceback" not in after
    finally:
        _close(pane)


@pytest.mark.timeout(420)  # the sum of the generous deadlines below, with room
def test_the_real_lab_exits_0_on_a_normal_quit_before_its_session_starts(tmp_path):
    pane = _lab_in_tmux(tmp_path, "")
    try:
        pane.wait_for("help", FIRST_SCREEN_S)  # the first screen
        # The run starts just after the first paint (`call_after_refresh`): until then ctrl+q has no run to
        # cancel and quits without asking. The footer's `X cancel run` (valid while a run is going) says it has
        # started; the status says the session is still being built behind it.
        screen = pane.wait_for("cancel run", 60)
        assert "starting: loading the simulator" in screen, screen
        pane.keys("C-q")
        pane.wait_for("Cancel the current run and quit", 60)
        pane.keys("y")
        after = pane.wait_for("lab-exit-status=", EXIT_S)
        assert "lab-exit-status=0" in after
        assert "Traceback" not in after and "rvlab: " not in after
    finally:
        _close(pane)


@async_test
async def test_a_crash_of_the_lab_itself_exits_1(tmp_path):
    # a bug in the lab's own UI code: Textual closes the app with return code 1 (and prints the traceback)
    app = make_app(tmp_path, fake_factory(), autostart=False)

    def broken():
        raise RuntimeError("a bug in a handler")

    with pytest.raises(RuntimeError, match="a bug in a handler"):
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            app.defer(broken)
            await wait_for(pilot, lambda: not app.is_running, what="the app to exit")
    assert app.return_code == 1
