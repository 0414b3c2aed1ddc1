"""A given task's physics does not depend on the tasks run before it (rvlab.loop.proposing.enter_scene builds a
world for each given task): in a reused world Bullet keeps state a restore cannot reset, so the same code on the
same layout ended differently after different tasks, and leaving one task out of a suite replay made a later
one diverge. Both conditions of a comparison, a resumed run and a suite with a task left out need the same
physics for the same task."""

from __future__ import annotations

import json
from pathlib import Path

from inprocess import run_rvlab

TASKS = """
[[tasks]]
name = "red_onto_green"
seed = 3
description = "Put cube_red on cube_green."
checks = [{ check = "on_top", a = "cube_red", b = "cube_green", tol = 0.01 }]

[[tasks]]
name = "blue_into_the_box"
seed = 5
description = "Put cube_blue in the box."
checks = [{ check = "in_box", obj = "cube_blue", tol = 0.01 }]
"""


def _posts(home: Path) -> dict[str, dict]:
    """Each task's final observation of its first attempt (`NNN-1`), by task name."""
    (run,) = (home / "runs").iterdir()
    names = [t["name"] for t in json.loads((run / "summary.json").read_text())["tasks"]]
    return {names[int(d.name.split("-")[0])]: json.loads((d / "post.json").read_text())["objects"]
            for d in sorted((run / "attempts").iterdir()) if d.name.endswith("-1")}


def test_a_task_ends_the_same_whether_or_not_another_ran_before_it(tmp_path):
    both, alone = tmp_path / "both.toml", tmp_path / "alone.toml"
    both.write_text(TASKS, encoding="utf-8")
    alone.write_text(TASKS[TASKS.index("[[tasks]]", 10):], encoding="utf-8")
    posts = []
    for path, home in ((both, tmp_path / "h1"), (alone, tmp_path / "h2")):
        code, out, err = run_rvlab(["--auto", "--llm", "scripted", "--task-file", str(path), "--no-store", "--json",
                                    "--home", str(home)], {})
        assert code == 0, err[-2000:]
        posts.append(_posts(home))
    assert posts[0]["blue_into_the_box"] == posts[1]["blue_into_the_box"]  # bit for bit
