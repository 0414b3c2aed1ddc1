"""`rvlab serve` in a real headless browser: Chromium (Debian's package) loads the page textual-serve serves,
the lab starts behind it (scripted stand-in backend, a temporary home) and draws; the test reads the page's
terminal through the DevTools protocol and checks that the world view and the task panel are on it.

The terminal draws on a canvas (xterm.js with WebGL), so its text is not in the DOM: a script installed before
the page's own captures the page's xterm.js Terminal as it is created, and the test reads its screen buffer."""

from __future__ import annotations

import asyncio
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time

import pytest

pytest.importorskip("textual_serve")
aiohttp = pytest.importorskip("aiohttp")  # textual-serve's own dependency: the DevTools client here

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium (apt-get install chromium; .ci/run does)")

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
  for (let i = 0; i < b.length; i++) out.push(b.getLine(i).translateToString(true));
  return out.join("\\n");
})()"""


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


async def _page_screen(url: str, profile: str, timeout: float) -> str:
    browser = subprocess.Popen([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                                f"--user-data-dir={profile}", "--remote-debugging-port=0",
                                "--window-size=1600,1000", "about:blank"],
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
                screen, end = "", time.monotonic() + timeout
                while time.monotonic() < end:
                    result = await tools.call("Runtime.evaluate", expression=READ_SCREEN, returnByValue=True)
                    screen = result.get("result", {}).get("value") or ""
                    if all(word in screen for word in WORDS):
                        return screen
                    await asyncio.sleep(0.5)
                return screen
    finally:
        browser.kill()
        browser.wait(10)


def test_the_lab_in_a_browser_shows_the_world_and_the_task(tmp_path):
    port = _free_port()
    env = dict(os.environ, RVLAB_CONFIG=os.devnull, RVLAB_SIM__REALTIME="0")
    serve = subprocess.Popen([sys.executable, "-m", "rvlab", "serve", "--llm", "scripted", "--home",
                              str(tmp_path / "home"), "--port", str(port)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    try:
        _wait_for_port(port, serve, 60)
        screen = asyncio.run(_page_screen(f"http://127.0.0.1:{port}/", str(tmp_path / "chromium"), 90))
    finally:
        serve.terminate()
        try:
            serve.wait(15)
        except subprocess.TimeoutExpired:
            serve.kill()
    assert all(word in screen for word in WORDS), f"the page did not show the lab:\n{screen}"
