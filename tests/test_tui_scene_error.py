"""A scene that does not load is one line and exit 2 before the lab opens (not a dialog offering Settings),
for `rvlab` as for `rvlab serve`."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


@pytest.mark.parametrize("command", [[], ["serve", "--port", "9"]])
def test_an_unknown_scene_is_one_line_and_exit_2(tmp_path, command):
    env = dict(os.environ, RVLAB_CONFIG=os.devnull)
    env.pop("TEXTUAL_DRIVER", None)
    done = subprocess.run([sys.executable, "-m", "rvlab", *command, "--scene", "nowhere", "--llm", "scripted",
                           "--home", str(tmp_path / "home")], capture_output=True, text=True, env=env,
                          stdin=subprocess.DEVNULL, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rvlab: error: --scene: ") and "nowhere" in lines[0]
    assert "scenes are" in lines[0] and "Traceback" not in done.stderr
