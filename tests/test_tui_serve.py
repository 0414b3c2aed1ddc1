"""`rvlab serve` in a real headless browser: Chromium (Debian's package) loads the page textual-serve serves,
the lab starts behind it (scripted stand-in backend, a temporary home) and draws; the test reads the page's
terminal through the DevTools protocol and checks that the world view and the task panel are on it, drawn
across the whole terminal; then resizes the browser window smaller and back (1600x900 -> 800x600 -> 1600x900)
and checks the lab redrew at each size and, back at the first, shows exactly what it showed before.

The terminal draws on a canvas (xterm.js with WebGL), so its text is not in the DOM: a script installed before
the page's own captures the page's xterm.js Terminal as it is created, and the test reads its screen buffer."""

from __future__ import annotations

import asyncio
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from typing import Any, Callable

import pytest

pytest.importorskip("textual_serve")
aiohttp = pytest.importorskip("aiohttp")  # textual-serve's own dependency: the DevTools client here

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium (apt-get install chromium; .ci/run does)")

CAPTURE = """
Object.defineProperty(Object.prototype, "terminal", {
  configurable: true,
  set(value) {
    window.__rvlabTerminal = value;
    Object.defineProperty(this, "terminal", {value, writable: true, configurable: true, enumerable: true});
  },
});
"""
WORDS = ("world", "task", "code", "log")  # the lab's panels, by their titles: the world view and the task first
READ_SCREEN = """(() => {
  const t = window.__rvlabTerminal;
  if (!t) return "";
  const b = t.buffer.active, out = [];
  for (let i = 0; i < t.rows; i++) {
    const line = b.getLine(b.viewportY + i);
    out.push(line ? line.translateToString(true, 0, t.cols) : "");
  }
  return out.join("\\n");
})()"""
TERMINAL_SIZE = "(() => { const t = window.__rvlabTerminal; return t ? [t.cols, t.rows] : null; })()"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"rvlab serve exited with {proc.returncode}: {proc.stderr.read()}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            time.sleep(0.2)
    raise AssertionError(f"rvlab serve did not listen on {port} within {timeout:g} s")


class DevTools:
    def __init__(self, ws) -> None:
        self.ws, self.next_id = ws, 0

    async def call(self, method: str, **params):
        self.next_id += 1
        await self.ws.send_str(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads((await self.ws.receive()).data)
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise AssertionError(f"{method}: {message['error']}")
                return message.get("result", {})


FOOTER_KEPT = "quit"  # the footer keeps ^q quit at every width (keymap.FOOTER_FIRST); it drops ^p palette first
LOADING = "loading embedding model"  # the one thing a lab waiting for the person changes on its own


class Page:
    """One Chromium tab on the served lab, driven over the DevTools protocol."""

    def __init__(self, tools: DevTools) -> None:
        self.tools = tools

    async def evaluate(self, expression: str):
        result = await self.tools.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return result.get("result", {}).get("value")

    async def screen(self) -> str:
        return await self.evaluate(READ_SCREEN) or ""

    async def terminal_size(self) -> tuple[int, int] | None:
        size = await self.evaluate(TERMINAL_SIZE)
        return tuple(size) if size else None

    async def closed(self) -> bool:
        return "-closed" in (await self.evaluate("document.body.className") or "")  # textual-serve's "Session ended"

    async def resize_window(self, width: int, height: int) -> None:
        window = await self.tools.call("Browser.getWindowForTarget")
        await self.tools.call("Browser.setWindowBounds", windowId=window["windowId"],
                              bounds={"width": width, "height": height})

    async def settled(self, timeout: float, size: tuple[int, int] | None = None,
                      until: Callable[[str], bool] | None = None) -> str:
        """The screen once the terminal has `size` (if given), the footer is drawn, three reads a second apart
        agree and `until(screen)` (if given) holds; the last read on timeout (the caller's assertion then says
        what was wrong with it). The footer counts as drawn by the key it keeps at any width: waiting for one it
        drops when short of room (the palette, gone at 800x600) sat out the whole timeout at the small size.

        Three equal reads are not enough on their own after a resize: the world view keeps showing its last
        frame, cut or padded to the new size, until the renderer has drawn one at that size, and on a busy
        machine that takes longer than the rest of the screen, which is by then still. `until` names what the
        screen is waiting for."""
        end, last, same = time.monotonic() + timeout, None, 0
        screen = ""
        while time.monotonic() < end:
            screen, now = await self.screen(), await self.terminal_size()
            lines = screen.split("\n")
            ready = (size is None or now == size) and FOOTER_KEPT in lines[-1] and not await self.closed()
            same = same + 1 if ready and screen == last else 0
            if same >= 2 and (until is None or until(screen)):
                return screen
            last = screen
            await asyncio.sleep(1)
        return screen

    async def new_size(self, old: tuple[int, int] | None, timeout: float) -> tuple[int, int] | None:
        """The terminal's size once it is no longer `old` and two reads half a second apart agree (the page's
        terminal follows a window resize on its own time: a fixed wait read the old size on a busy machine);
        the last read on timeout."""
        end, last = time.monotonic() + timeout, None
        size = await self.terminal_size()
        while time.monotonic() < end:
            size = await self.terminal_size()
            if size != old and size == last:
                return size
            last = size
            await asyncio.sleep(0.5)
        return size


async def _in_browser(url: str, profile: str, scenario) -> Any:
    browser = subprocess.Popen([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                                f"--user-data-dir={profile}", "--remote-debugging-port=0",
                                "--window-size=1600,900", "about:blank"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        match = None
        deadline = time.monotonic() + 30
        while match is None and time.monotonic() < deadline:
            line = browser.stderr.readline()
            match = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
        assert match, "Chromium did not open its DevTools port"
        devtools_port = match.group(1)
        async with aiohttp.ClientSession() as http:
            async with http.put(f"http://127.0.0.1:{devtools_port}/json/new?about:blank") as reply:
                page = await reply.json(content_type=None)
            async with http.ws_connect(page["webSocketDebuggerUrl"], max_msg_size=0) as ws:
                tools = DevTools(ws)
                await tools.call("Page.enable")
                await tools.call("Page.addScriptToEvaluateOnNewDocument", source=CAPTURE)
                await tools.call("Page.navigate", url=url)
                return await scenario(Page(tools))
    finally:
        browser.kill()
        browser.wait(10)


async def _show_then_resize(page: Page) -> dict[str, Any]:
    seen: dict[str, Any] = {}
    screen, end = "", time.monotonic() + 180
    while time.monotonic() < end:
        screen = await page.screen()
        if all(word in screen for word in WORDS):
            break
        await asyncio.sleep(0.5)
    seen["first"] = screen
    if not all(word in screen for word in WORDS):
        return seen
    # the lab waiting for the person (first proposal) is still; then smaller and back, as a person drags
    # the window's corner
    end = time.monotonic() + 300
    while time.monotonic() < end and "waiting for you" not in await page.screen() and not await page.closed():
        await asyncio.sleep(1)
    seen["closed"] = await page.closed()
    if seen["closed"] or "waiting for you" not in await page.screen():
        seen["large"] = await page.screen()
        return seen
    # let the embedding model load first (its note changes the status line): torch and the model, seconds of
    # CPU, minutes on a busy machine; the resizes below still cope with it finishing between them
    end = time.monotonic() + 240
    while time.monotonic() < end and LOADING in await page.screen() and not await page.closed():
        await asyncio.sleep(1)
    seen["large"] = await page.settled(60, until=_world_fills_its_panel)
    seen["large_size"] = await page.terminal_size()
    for _ in range(2):
        large = seen["large"]
        await page.resize_window(800, 600)
        small_size = await page.new_size(seen["large_size"], 60)
        # smaller: the lab's layout at the new size, with the world view drawn across its panel (a frame of
        # the new width, not the large one cut down)
        seen["small"], seen["small_size"] = await page.settled(120, small_size, until=_world_fills_its_panel), \
            small_size
        await page.resize_window(1600, 900)
        # back: what was there before (the world view redrawn at this size again), or the loading note's change
        seen["again"] = await page.settled(
            120, seen["large_size"], until=lambda screen: screen == large or _loading_changed(large, screen))
        if not _loading_changed(large, seen["again"]):
            break
        seen["large"] = seen["again"]  # the model finished loading meanwhile (a busy machine): once more
    seen["again_size"], seen["closed_at_end"] = await page.terminal_size(), await page.closed()
    return seen


def _loading_changed(before: str, after: str) -> bool:
    return (LOADING in before) != (LOADING in after)


def _world_rows(screen: str) -> list[str]:
    """The world view's rows: what lies between the two side borders of its panel, below `─ world ─`."""
    lines = screen.split("\n")
    top = next((i for i, line in enumerate(lines) if "─ world ─" in line), None)
    if top is None:
        return []
    start = lines[top].index("─ world ─")
    left = lines[top].rfind("╭", 0, start)
    right = lines[top].find("╮", start)
    rows = []
    for line in lines[top + 1:]:
        if left < 0 or right < 0 or len(line) <= right or line[left] != "│" or line[right] != "│":
            break
        rows.append(line[left + 1:right])
    return rows


def _world_fills_its_panel(screen: str) -> bool:
    """The camera image spans the world panel's width on every row (half blocks edge to edge)."""
    rows = _world_rows(screen)
    return bool(rows) and all(row.strip() and set(row) == {"\u2580"} for row in rows)


def _stop_group(proc: subprocess.Popen) -> None:
    """End textual-serve and, with it or after it, every process of its group (the tab's lab, its workers)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(15)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(10)


@needs_chromium
@pytest.mark.long  # minutes: a real browser, the lab to its first proposal, three sizes
@pytest.mark.timeout(900)  # a session to its first proposal in a browser, at three sizes (slow on a busy machine)
def test_the_lab_in_a_browser_shows_the_world_and_the_task_and_redraws_after_a_resize(tmp_path):
    port = _free_port()
    env = dict(os.environ, RVLAB_CONFIG=os.devnull, RVLAB_SIM__REALTIME="0")
    # its own process group: textual-serve and the lab it started for the tab end together
    serve = subprocess.Popen([sys.executable, "-m", "rvlab", "serve", "--llm", "scripted", "--home",
                              str(tmp_path / "home"), "--port", str(port)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                             start_new_session=True)
    try:
        _wait_for_port(port, serve, 60)
        seen = asyncio.run(_in_browser(f"http://127.0.0.1:{port}/", str(tmp_path / "chromium"), _show_then_resize))
    finally:
        _stop_group(serve)
    screen = seen["first"]
    assert all(word in screen for word in WORDS), f"the page did not show the lab:\n{screen}"

    large = seen["large"]
    assert not seen["closed"], f"the lab closed (textual-serve: Session ended); its last screen:\n{large}"
    assert "waiting for you" in large, f"the lab never came to the first proposal:\n{large}"
    small, again = seen["small"], seen["again"]
    assert not seen["closed_at_end"], f"the lab closed while resized; its last screen:\n{again}"
    cols, rows = seen["large_size"]
    # the lab draws the whole terminal: every row, the status line and the panels to the right edge
    assert len(large.split("\n")) == rows and "objects" in large, large
    assert max(len(line) for line in large.split("\n")) > cols - 3, f"not drawn to the right edge:\n{large}"
    small_cols, small_rows = seen["small_size"]
    assert small_cols < cols and small_rows < rows, seen
    assert small != large and "waiting for you" in small, f"the lab did not redraw smaller:\n{small}"
    assert _world_fills_its_panel(large) and _world_fills_its_panel(small), f"a world view not redrawn:\n{small}"
    assert seen["again_size"] == seen["large_size"]
    # back at the first size, the screen is what it was: nothing of the small layout is left over
    before, after = large.split("\n"), again.split("\n")
    diff = [f"row {i}: {b!r} -> {a!r}" for i, (b, a) in enumerate(zip(before, after)) if a != b]
    assert not diff and len(before) == len(after), "after resizing back:\n" + "\n".join(diff) + f"\n{again}"



def test_a_tab_starts_the_installed_rvlab_from_a_folder_holding_another(tmp_path):
    # `rvlab serve` started where a folder named rvlab sits: the tab's command must not import it
    import shlex

    from rvlab.tui.serve import lab_command

    (tmp_path / "rvlab").mkdir()
    (tmp_path / "rvlab" / "__init__.py").write_text("raise ImportError('not the rvlab you installed')\n")
    out = subprocess.run(shlex.split(lab_command()) + ["--version"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("rvlab")


def test_a_lab_that_fails_to_start_shows_its_error_in_the_page():
    # textual-serve leaves the page on its splash and writes the child's stderr to the server's terminal;
    # the tab's terminal gets the status and the error instead, its control characters escaped
    import shlex

    from textual_serve.download_manager import DownloadManager

    from rvlab.tui.serve import lab_service_class

    failing = shlex.join([sys.executable, "-c", "import sys; sys.stderr.write('Traceback ...\\n\\x1b]0;PWNED\\x07"
                                                "ImportError: boom\\n'); sys.exit(3)"])
    page: list[bytes] = []

    async def write_bytes(data: bytes) -> bool:
        page.append(data)
        return True

    async def ignore(*_: Any) -> None:
        return None

    async def session() -> None:
        service = lab_service_class()(failing, write_bytes=write_bytes, write_str=ignore, close=ignore,
                                      download_manager=DownloadManager())
        await service.start(80, 24)
        await asyncio.wait_for(service._task, 60)

    asyncio.run(session())
    shown = b"".join(page)
    assert b"status 3" in shown and b"ImportError: boom" in shown
    assert b"PWNED\x07" not in shown and b"\\x1b]0;PWNED\\x07" in shown  # the child's escapes are text
