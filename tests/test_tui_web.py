"""The lab as `rvlab serve` runs it, without a browser: under Textual's web driver it draws the browser
terminal's size from its first frame, and a lab without app focus (a browser tab starts that way: the web
driver posts AppBlur at start) keeps its footer current without crashing. The browser itself, with resizing,
is tests/test_tui_serve.py."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time

from textual import events
from textual.widgets import Footer

from rvlab.config import Settings
from rvlab.tui.app import LabApp
from rvlab.tui.launch import TerminalGuard
from rvlab.tui.screens.dialogs import ConfirmModal
from test_tui_support import async_test, fake_factory, wait_for


def make_app(tmp_path, **kw):
    s = Settings()
    s.home = str(tmp_path / "home")
    s.llm.backend = "scripted"
    s.llm.ollama_host = "http://127.0.0.1:9"
    return LabApp(s, session_factory=fake_factory(), renderer=False, **kw)


@async_test
async def test_a_lab_without_app_focus_keeps_its_footer_current_and_stays_up(tmp_path):
    # the loop changes what is valid without a key press; the lab redraws the footer itself then, and that
    # recompose once ran in the screen's context and raised ReactiveError, closing the lab (in a browser tab,
    # as soon as the first session started)
    app = make_app(tmp_path, autostart=False)
    async with app.run_test(size=(160, 48)) as pilot:
        await pilot.pause()
        app.post_message(events.AppBlur())
        await wait_for(pilot, lambda: not app.app_focus, what="the app to lose focus")
        app.start_run()
        await wait_for(pilot, lambda: app.lab.stage == "proposal", what="the first proposal")
        footer = app.lab.query_one(Footer)
        await wait_for(pilot, lambda: "approve" in [k.description for k in footer.query("FooterKey")],
                       what="the footer to offer approve")
        assert app.is_running and not app.app_focus
        await app.run_action("quit")  # a run is going: the lab asks first; quit again answers
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the quit question")
        await app.run_action("quit")
        await wait_for(pilot, lambda: not app.is_running, what="the app to exit")
    assert app.return_code == 0


def test_the_terminal_guard_keeps_the_browser_size_for_the_web_driver(tmp_path, monkeypatch):
    monkeypatch.setenv("COLUMNS", "177")
    monkeypatch.setenv("ROWS", "50")
    monkeypatch.setenv("LINES", "50")
    monkeypatch.setenv("TEXTUAL_DRIVER", "textual.drivers.web_driver:WebDriver")
    with TerminalGuard(tmp_path / "out.log"):
        assert os.environ["COLUMNS"] == "177" and os.environ["ROWS"] == "50"
    monkeypatch.delenv("TEXTUAL_DRIVER")
    with TerminalGuard(tmp_path / "out.log"):  # in a terminal they would pin the size: the terminal knows
        assert "COLUMNS" not in os.environ and "LINES" not in os.environ
    assert os.environ["COLUMNS"] == "177" and os.environ["LINES"] == "50"


def _packet(kind: bytes, payload: dict) -> bytes:
    data = json.dumps(payload).encode()
    return kind + len(data).to_bytes(4, "big") + data


def test_the_lab_under_the_web_driver_draws_the_whole_browser_terminal(tmp_path):
    """As textual-serve starts it (COLUMNS/ROWS are the page's terminal; packets on stdin and stdout): the
    first frames fill every column; the lab once drew 80 columns wide (the rest of the page never drawn)."""
    cols, rows = 150, 40
    env = dict(os.environ, RVLAB_CONFIG=os.devnull, RVLAB_LLM__BACKEND="scripted", RVLAB_HOME=str(tmp_path / "home"),
               RVLAB_SIM__REALTIME="0", TEXTUAL_DRIVER="textual.drivers.web_driver:WebDriver",
               TEXTUAL_COLOR_SYSTEM="truecolor", COLUMNS=str(cols), ROWS=str(rows))
    env.pop("LINES", None)
    stderr = tmp_path / "stderr.txt"  # a file, not a pipe nobody drains (a traceback would fill it and block)
    with open(stderr, "wb") as err:
        lab = subprocess.Popen([sys.executable, "-m", "rvlab"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=err, env=env)
    text, problems = [], []

    def read() -> None:
        out = lab.stdout
        while (line := out.readline()) and line != b"__GANGLION__\n":
            pass
        while True:
            kind = out.read(1)
            if not kind:
                return
            if kind not in b"DMP":
                problems.append(kind + out.read(100))  # stray output in the packet stream
                return
            payload = out.read(int.from_bytes(out.read(4), "big"))
            if kind == b"D":
                text.append(payload.decode("utf-8", "replace"))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not ("help" in "".join(text) and f"\x1b[{rows};" in "".join(text)):
            time.sleep(0.2)
        try:
            lab.stdin.write(_packet(b"M", {"type": "quit"}))
            lab.stdin.flush()
            lab.wait(60)
        except (BrokenPipeError, subprocess.TimeoutExpired):
            pass
    finally:
        if lab.poll() is None:
            lab.kill()
            lab.wait(10)
    drawn = "".join(text)
    assert "help" in drawn, f"the lab drew no first screen: {stderr.read_text(errors='replace')[-3000:]}"
    assert not problems, problems
    lines = [re.sub(r"\x1b\[[0-9;?<>$]*[A-Za-z]|\x1b\][^\x07]*\x07", "", piece)
             for piece in re.split(r"\x1b\[\d+;\d+H|\r?\n", drawn)]
    assert max(len(line) for line in lines) == cols
    assert max(int(r) for r in re.findall(r"\x1b\[(\d+);\d+H", drawn)) == rows



@async_test
async def test_the_status_line_takes_the_height_its_text_needs_now(tmp_path):
    # it once kept the height of an earlier text: a second line for a context that no longer needed one (what
    # the browser showed changed at the next resize), or one line, cutting the context off, when it grew
    from textual.app import App

    from rvlab.tui.widgets.status_bar import LoopStatus

    class One(App):
        def compose(self):
            yield LoopStatus(id="status")

    app = One()
    async with app.run_test(size=(100, 10)) as pilot:
        status = app.query_one(LoopStatus)
        status.set("waiting", "waiting for you: review the proposed task", "task 1 · tabletop")
        await pilot.pause()
        assert status.size.height == 1
        status.context = "task 1 · loading embedding model… · scripted · tabletop · run 20261216-111800-6c0c11"
        await wait_for(pilot, lambda: status.size.height == 2, 5, what="the status line to take two lines")
        status.context = "task 1 · scripted · tabletop"
        await wait_for(pilot, lambda: status.size.height == 1, 5, what="the status line to take one line")
        status.set("waiting", "waiting for you: review the skill code  —  a approve & run · e edit · d diff")
        await wait_for(pilot, lambda: status.size.height == 2, 5, what="a longer text to take two lines")
