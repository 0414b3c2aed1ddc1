"""What a selector picked is shown in the headless log of a real run, as `--dry-run` shows it, and text from
the task file (its description, which the log echoes) reaches the terminal escaped. The scripted backend is
the labelled offline stand-in: this is plumbing, not evidence of learning."""

from __future__ import annotations

import json
import os
from pathlib import Path

from inprocess import completed

from rvlab.goals.observe import seeded_observation
from rvlab.goals.selectors import resolve

HOSTILE = "\x1b]0;owned\x07the cube \x1b[2Jnearest the robot\x9b31m into the box"
SELECTOR = {"select": "nearest", "to": "robot", "kind": "cube"}


def test_a_run_shows_what_its_selector_picked_and_escapes_the_task_files_text(tmp_path: Path) -> None:
    near = resolve(SELECTOR, seeded_observation("tabletop", 4))
    path = tmp_path / "tasks.json"
    path.write_text(json.dumps({"tasks": [{"name": "nearest_in_box", "description": HOSTILE, "seed": 4,
                                           "checks": [{"check": "in_box", "obj": SELECTOR}]}]}))
    out = completed(["--auto", "--task-file", str(path), "--llm", "scripted", "--json", "--home",
                     str(tmp_path / "home")], {"RVLAB_CONFIG": os.devnull})
    assert out.returncode in (0, 1), out.stderr[-2000:]
    (task,) = json.loads(out.stdout)["tasks"]
    assert task["name"] == "nearest_in_box"
    picked = [line.split("selected: ", 1)[1] for line in out.stderr.splitlines() if "selected: " in line]
    assert picked == [f"checks[0].obj: the cube nearest to robot = {near}"]
    assert not any(c in out.stderr for c in "\x1b\x07\x9b")  # nothing the terminal would act on
    assert "\\x1b]0;owned\\x07the cube \\x1b[2Jnearest" in out.stderr  # the description, visible
