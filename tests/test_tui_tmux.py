"""The real `rvlab` binary in a tmux pane: send keys, read the screen, through one proposal-to-stored-skill flow.

A private tmux server (its own socket) so nothing else's sessions are touched; skipped without tmux.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

TMUX = shutil.which("tmux")
pytestmark = pytest.mark.skipif(TMUX is None, reason="tmux is not installed")


def rvlab_binary() -> str:
    candidate = Path(sys.executable).with_name("rvlab")
    return str(candidate) if candidate.exists() else (shutil.which("rvlab") or "")


class Pane:
    def __init__(self, socket: str) -> None:
        self.socket = socket

    def tmux(self, *args: str, check: bool = True) -> str:
        out = subprocess.run([TMUX, "-L", self.socket, *args], capture_output=True, text=True, timeout=20)
        if check and out.returncode != 0:
            raise AssertionError(f"tmux {' '.join(args)} failed: {out.stderr}")
        return out.stdout

    def screen(self, escapes: bool = False) -> str:
        return self.tmux("capture-pane", "-p", *(["-e"] if escapes else []), "-t", "lab", check=False)

    def keys(self, *keys: str) -> None:
        self.tmux("send-keys", "-t", "lab", *keys)

    def wait_for(self, text: str, timeout: float = 60.0) -> str:
        deadline = time.monotonic() + timeout
        screen = ""
        while time.monotonic() < deadline:
            screen = self.screen()
            if text in screen:
                return screen
            if not self.alive():
                break
            time.sleep(0.2)
        raise AssertionError(f"{text!r} did not appear within {timeout:g} s; the screen was:\n{screen}")

    def alive(self) -> bool:
        out = self.tmux("list-panes", "-t", "lab", "-F", "#{pane_dead}", check=False)
        return out.strip() == "0"


def test_proposal_to_stored_skill_in_a_real_terminal(tmp_path):
    binary = rvlab_binary()
    if not binary:
        pytest.skip("the rvlab command is not installed")
    home = tmp_path / "home"
    socket = f"rvlab-test-{os.getpid()}"
    pane = Pane(socket)
    env = {
        "RVLAB_CONFIG": os.devnull,  # the person's own rvlab.toml must not leak in
        "RVLAB_SIM__REALTIME": "0",
        "COLORTERM": "truecolor",
        "TERM": "xterm-256color",
    }
    exports = " ".join(f"{k}={v}" for k, v in env.items())
    # the exit status is printed after the lab closes (and the pane kept a while to read it)
    command = (f"sh -c 'env -u COLUMNS -u LINES {exports} {binary} --home {home} --llm scripted --tasks 1; "
               f"echo lab-exit-status=$?; sleep 60'")
    pane.tmux("-f", "/dev/null", "new-session", "-d", "-s", "lab", "-x", "160", "-y", "48", command)
    try:
        # the footer's `f1 help` is on the first screen (a hang guard, not a speed figure: a timed assertion
        # failed on a loaded machine, and speed is a benchmark's to print)
        pane.wait_for("help", 30)

        screen = pane.wait_for("waiting for you: review the proposed task", 90)
        assert "task 1" in screen and "checks:" in screen  # numbered from 1, as --auto
        assert "Traceback" not in screen and "pybullet build time" not in screen
        pane.keys("a")
        pane.wait_for("waiting for you: review the skill code", 120)
        pane.wait_for("def run(robot", 10)
        pane.keys("a")
        screen = pane.wait_for("waiting for you: review the verdict", 120)
        assert "SUCCESS" in pane.screen()
        colours = pane.screen(escapes=True)
        assert "\u2580" in colours and "38;2;" in colours  # the camera view: truecolor half blocks
        pane.keys("a")
        pane.wait_for("Store as a skill", 60)
        pane.keys("C-s")
        pane.wait_for("run finished: 1 of 1 tasks succeeded", 60)
        stored = list((home / "library" / "skills").glob("*/v1.py"))
        names = {p.parent.name for p in stored}
        assert len(names) >= 6  # the five seed skills and the one just learned
        assert (home / "runs").is_dir() and list((home / "runs").glob("*/events.jsonl"))

        pane.keys("C-q")
        after = pane.wait_for("lab-exit-status=", 30)
        assert "lab-exit-status=0" in after
        assert "Traceback" not in after
    finally:
        pane.tmux("kill-server", check=False)
