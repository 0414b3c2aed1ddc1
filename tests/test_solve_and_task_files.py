"""`rvlab solve` and `rvlab --auto --task-file`: tasks from people run like curriculum tasks (events, run directory,
--json summary, exit codes), with their checks shown first. The scripted backend is the labelled offline stand-in:
these are plumbing tests, not evidence of learning."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

from inprocess import completed, without_rvlab_settings

from rvlab.loop.recorder import read_jsonl


def rvlab(*args: str, home: Path) -> subprocess.CompletedProcess:
    """`rvlab ARGS --home HOME` run in this process (tests/inprocess.py), with no user config file: these tests are
    about what rvlab does with the input, not about its process."""
    return completed([*args, "--home", str(home)], {"RVLAB_CONFIG": os.devnull})


def run_dir(home: Path) -> Path:
    (path,) = list((home / "runs").iterdir())
    return path


def test_solve_shows_the_checks_then_runs_verifies_and_stores(tmp_path):
    out = rvlab("solve", "Put the blue cube in the box", "--llm", "scripted", "--json", home=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "checks from the phrase rules: in_box(obj=cube_blue); unchanged(except=[cube_blue])" in out.stderr
    summary = json.loads(out.stdout)
    (task,) = summary["tasks"]
    assert task["name"] == "user_put_blue_cube_in_box" and task["success"] and task["checks_origin"] == "phrase_rules"
    assert task["critic_only"] is False and task["skill"] and task["failure"] == ""
    events = [e["kind"] for e in read_jsonl(run_dir(tmp_path) / "events.jsonl")]
    assert events.index("proposal_ready") < events.index("decomposition_ready") < events.index("code_ready")
    assert "skill_stored" in events
    decomposition = json.loads((run_dir(tmp_path) / "attempts" / "000-0" / "decomposition.json").read_text())
    assert decomposition["subgoals"][0]["obj"] == "cube_blue" and decomposition["subgoals"][0]["action"] == "in_box"


def test_solve_without_store_and_with_given_checks(tmp_path):
    checks = json.dumps([{"check": "on_top", "a": "cube_yellow", "b": "cube_blue"}])
    out = rvlab("solve", "Yellow goes on blue", "--name", "yellow_up", "--checks", checks, "--no-store",
                "--llm", "scripted", "--json", home=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    (task,) = json.loads(out.stdout)["tasks"]
    assert (task["name"], task["success"], task["checks_origin"], task["skill"]) == ("yellow_up", True, "given", None)
    assert "not stored (loop.store = false)" in out.stderr
    listed = rvlab("skills", "list", "--json", home=tmp_path)
    skills = json.loads(listed.stdout)["skills"]
    assert skills and all(s["provenance"]["source"] == "seed" for s in skills)


def test_solve_fails_with_exit_1_and_names_why(tmp_path):
    checks = json.dumps([{"check": "near_xy", "obj": "cube_red", "xy": [0.9, 0.0]}])
    out = rvlab("solve", "far away", "--checks", checks, "--llm", "scripted", "--json", home=tmp_path)
    assert out.returncode == 1
    summary = json.loads(out.stdout)
    (task,) = summary["tasks"]
    assert not task["success"] and "outside the workspace" in task["failure"]
    assert summary["exit_code"] == 1 and "--min-success" not in summary["exit_reason"]  # a flag never given
    given = rvlab("--min-success", "0.5", "solve", "far away", "--checks", checks, "--llm", "scripted", "--json",
                  home=tmp_path)
    assert given.returncode == 1 and "--min-success 50%" in json.loads(given.stdout)["exit_reason"]


def test_bad_input_is_one_line_with_exit_2(tmp_path):
    for args, message in ((("solve", "x", "--checks", "[{"), "--checks: not valid JSON"),
                          (("solve", "x", "--name", "Bad Name"), "--name: 'Bad Name' must be snake_case"),
                          (("--auto", "--task-file", str(tmp_path / "nope.toml")), "nope.toml: no such task file")):
        out = rvlab(*args, "--llm", "scripted", home=tmp_path)
        assert out.returncode == 2 and message in out.stderr, out.stderr
        assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1


TASKS = '''
[[tasks]]
name = "yellow_on_blue"
description = "Stack cube_yellow on top of cube_blue."
checks = [{check = "on_top", a = "cube_yellow", b = "cube_blue"}, {check = "unchanged", except = ["cube_yellow"]}]
[[tasks]]
name = "purple_on_orange"
description = "Stack cube_purple on cube_orange."
scene = "six_cubes"
[[tasks]]
name = "wave_at_the_camera"
description = "wave at the camera"
[[tasks]]
name = "tower_anywhere"
description = "make a tower of all four cubes"
'''


def test_a_task_file_runs_every_task_in_its_scene_and_labels_critic_only(tmp_path):
    path = tmp_path / "tasks.toml"
    path.write_text(TASKS)
    out = rvlab("--auto", "--task-file", str(path), "--llm", "scripted", "--json", home=tmp_path / "home")
    assert out.returncode == 0, out.stderr[-3000:]
    summary = json.loads(out.stdout)
    assert summary["task_file"] == str(path.resolve())
    got = [(t["name"], t["scene"], t["checks_origin"], t["critic_only"]) for t in summary["tasks"]]
    assert got == [("yellow_on_blue", "tabletop", "given", False), ("purple_on_orange", "six_cubes", "phrase_rules", False),
                   ("wave_at_the_camera", "tabletop", "none", True), ("tower_anywhere", "tabletop", "phrase_rules", False)]
    assert [t["success"] for t in summary["tasks"]] == [True, True, False, True]
    # the scripted stand-in cannot judge words: a critic-only task is never verified, so nothing is stored for it
    assert summary["tasks"][2]["skill"] is None and summary["tasks"][2]["attempts"] == 1  # loop.critic_only_retries
    assert "critic-only, judged by the LLM critic alone" in out.stderr and "(critic-only)" in out.stderr
    recorded = json.loads((run_dir(tmp_path / "home") / "tasks.json").read_text())
    assert [t["name"] for t in recorded["tasks"]] == ["yellow_on_blue", "purple_on_orange", "wave_at_the_camera",
                                                      "tower_anywhere"]


def test_a_task_file_run_resumes_from_its_own_record(tmp_path):
    path = tmp_path / "tasks.toml"
    path.write_text(TASKS)
    home = tmp_path / "home"
    first = rvlab("--auto", "--task-file", str(path), "--tasks", "1", "--llm", "scripted", "--json", home=home)
    assert first.returncode == 0, first.stderr[-2000:]
    path.write_text("garbage [[")  # the run keeps its own copy of the tasks
    again = rvlab("--auto", "--resume", str(run_dir(home)), "--tasks", "3", "--json", home=home)
    assert again.returncode == 0, again.stderr[-2000:]
    names = [t["name"] for t in json.loads(again.stdout)["tasks"]]
    assert names == ["yellow_on_blue", "purple_on_orange", "wave_at_the_camera"]


def test_by_default_the_critic_is_asked_only_where_it_decides_the_verdict(tmp_path):
    """loop.critic = when_it_decides under checks_veto: no critic call for a task whose checks decide."""
    path = tmp_path / "tasks.toml"
    path.write_text(TASKS)
    out = completed(["--auto", "--task-file", str(path), "--llm", "scripted", "--json", "--home",
                     str(tmp_path / "home")], without_rvlab_settings())
    assert out.returncode == 0, out.stderr[-2000:]
    roles = [(r["task_id"], r["role"]) for r in read_jsonl(run_dir(tmp_path / "home") / "llm.jsonl")]
    assert (0, "critic") not in roles and (1, "critic") not in roles and (2, "critic") in roles
    assert (3, "critic") not in roles
    tasks = json.loads(out.stdout)["tasks"]
    assert tasks[0]["success"] and tasks[0]["critic_success"] is None


def refused_before_anything(out: subprocess.CompletedProcess, home: Path, *fields: str) -> None:
    """A refused command: exit 2, one error line naming `fields`, no traceback, nothing on stdout (so `--json`
    readers get no half document), and no run directory."""
    assert out.returncode == 2, (out.returncode, out.stderr[-2000:])
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rvlab: error: "), out.stderr[-2000:]
    assert all(field in lines[0] for field in fields), (fields, lines[0])
    assert out.stdout == ""
    assert not (home / "runs").exists() or not any((home / "runs").iterdir())


def test_an_unknown_scene_in_a_task_file_is_refused_before_a_run_directory(tmp_path):
    file_level = tmp_path / "file_level.toml"
    file_level.write_text('scene = "nowhere"\n[[tasks]]\nname = "red_in_box"\ndescription = "put cube_red in the box"\n')
    per_task = tmp_path / "per_task.toml"
    per_task.write_text(TASKS.replace('scene = "six_cubes"', 'scene = "nowhere"'))
    home = tmp_path / "home"
    for path, field in ((file_level, "file_level.toml: scene"), (per_task, "tasks[1] (purple_on_orange).scene")):
        for extra in ((), ("--dry-run",), ("--json",)):
            out = rvlab("--auto", "--task-file", str(path), "--llm", "scripted", *extra, home=home)
            refused_before_anything(out, home, field, "'nowhere'")


def test_an_unknown_check_or_object_is_refused_before_anything_runs(tmp_path):
    home = tmp_path / "home"
    for check, named in (('{check = "in_boxx", obj = "cube_red"}', "'in_boxx'"),
                         ('{check = "in_box", obj = "cube_nope"}', "'cube_nope'")):
        path = tmp_path / "tasks.toml"
        path.write_text(f'[[tasks]]\nname = "red_in_box"\ndescription = "put cube_red in the box"\nchecks = [{check}]\n')
        for extra in ((), ("--dry-run",)):
            out = rvlab("--auto", "--task-file", str(path), "--llm", "scripted", *extra, home=home)
            refused_before_anything(out, home, "tasks[0] (red_in_box).checks[0]", named)
    checks = json.dumps([{"check": "in_box", "obj": "cube_nope"}])
    for extra in ((), ("--dry-run",), ("--json",)):
        out = rvlab("solve", "put the cube in the box", "--checks", checks, "--llm", "scripted", *extra, home=home)
        refused_before_anything(out, home, "--checks", "'cube_nope'", "cube_red")


def test_deeply_nested_checks_or_task_files_are_one_line_with_exit_2(tmp_path):
    home, deep = tmp_path / "home", "[" * 5000 + "]" * 5000
    out = rvlab("solve", "put cube_red in the box", "--checks", deep, "--llm", "scripted", home=home)
    refused_before_anything(out, home, "--checks: nested more than")
    path = tmp_path / "deep.json"
    path.write_text(deep)
    out = rvlab("--auto", "--task-file", str(path), "--llm", "scripted", "--json", home=home)
    refused_before_anything(out, home, "deep.json: nested more than")


def test_a_dry_run_says_where_the_checks_came_from_as_the_run_does(tmp_path):
    from rvlab.tasks.given import ORIGIN_WORDS

    out = rvlab("solve", "Put the blue cube in the box", "--dry-run", "--llm", "scripted", home=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert f"checks {ORIGIN_WORDS['phrase_rules']}: in_box(obj=cube_blue)" in out.stdout


def test_the_readme_solve_examples_get_checks_that_say_what_they_ask(tmp_path):
    for text, expected in (("make a tower of all four cubes", [("stack", ["cube_red", "cube_green", "cube_blue",
                                                                         "cube_yellow"])]),
                           ("put cube_green and cube_blue into the box", [("in_box", "cube_green"),
                                                                           ("in_box", "cube_blue"),
                                                                           ("unchanged", None)])):
        out = rvlab("solve", text, "--dry-run", "--llm", "scripted", "--json", home=tmp_path)
        assert out.returncode == 0, out.stderr[-2000:]
        (task,) = json.loads(out.stdout)["tasks"]
        assert task["checks_origin"] == "phrase_rules" and not task["critic_only"]
        assert [(c["check"], c.get("objs") or c.get("obj")) for c in task["checks"]] == expected
