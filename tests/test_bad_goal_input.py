"""Bad goal input in a task file is refused before anything runs, with one line that names the file, the task,
the field and the argument at fault: a malformed selector, a relational check with a bad direction, frac or
side, a judge of the wrong type. And a name from the file that holds escape sequences reaches the terminal
escaped.

Each case is asserted by its data (exit code 2, one line, the file, the task's index and name, the field path
and the argument the line names, parsed by one pattern), never by the prose around them.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rvlab.cli import main

ERROR = re.compile(r"^rvlab: error: (?:--suite: )?(?P<file>[^:]+): tasks\[(?P<index>\d+)\] \((?P<task>\w+)\)\."
                   r"(?P<field>[a-z_]+(?:\[\d+\])?(?:\.[a-z_]+)?)(?:: checks\[\d+\])?: (?P<rest>.*)$")
"""`rvlab: error: FILE: tasks[I] (NAME).FIELD: ...`: where a task file's problem is (taskfile.TaskSpec.where)."""


def _task_file(tmp_path: Path, line: str) -> Path:
    path = tmp_path / "tasks.toml"
    path.write_text(f'[[tasks]]\nname = "bad_task"\ndescription = "x"\n{line}\n')
    return path


def _refusal(path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> re.Match[str]:
    args = ["--home", str(tmp_path / "home"), *extra] if extra else \
        ["--home", str(tmp_path / "home"), "--auto", "--task-file", str(path), "--dry-run", "--llm", "scripted",
         "--scene", "tabletop"]
    code = main(args)
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err, (code, err)
    m = ERROR.match(err)
    assert m is not None, err
    assert Path(m["file"]).name == path.name and (m["index"], m["task"]) == ("0", "bad_task")
    return m


def _argument(rest: str) -> str | None:
    """The argument a check's problem names: `check NAME: 'ARG' ...`."""
    m = re.match(r"check \w+: '(\w+)'", rest)
    return m[1] if m else None


@pytest.mark.parametrize("selector, field", [
    ('{select = "nearst", to = "robot"}', None),            # no such selector
    ('{select = "nearest", to = "robot", colour = "red"}', "colour"),  # no such selector field
    ('{select = "nearest"}', None),                        # nearest needs 'to'
    ('{select = "leftmost", to = "robot"}', None),          # leftmost takes no 'to'
    ('{select = "all", kind = "sphere"}', None),            # no such kind
])
def test_a_malformed_selector_is_one_line_naming_the_check_argument(tmp_path, capsys, selector, field):
    m = _refusal(_task_file(tmp_path, f'checks = [{{check = "in_box", obj = {selector}}}]'), tmp_path, capsys)
    assert m["field"] == "checks[0].obj"
    if field is not None:
        assert f"'{field}'" in m["rest"]


@pytest.mark.parametrize("check, argument", [
    ('{check = "offset", obj = "cube_red", d = 0.1, direction = "upwards"}', "direction"),
    ('{check = "offset", obj = "cube_red", d = 0.1, direction = 3}', "direction"),
    ('{check = "between", obj = "cube_red", a = "cube_blue", b = "cube_green", frac = 1.5}', "frac"),
    ('{check = "between", obj = "cube_red", a = "cube_blue", b = "cube_green", frac = "half"}', "frac"),
    ('{check = "beside", obj = "cube_red", ref = "cube_blue", side = "up"}', "side"),
    ('{check = "beside", obj = "cube_red", ref = "cube_blue", side = ["left"]}', "side"),
])
def test_a_relational_check_with_a_bad_argument_names_it(tmp_path, capsys, check, argument):
    m = _refusal(_task_file(tmp_path, f"checks = [{check}]"), tmp_path, capsys)
    assert m["field"] == "checks[0]" and _argument(m["rest"]) == argument


@pytest.mark.parametrize("judge, argument", [
    ('"in the box"', None),
    ("7", None),
    ('[{check = "between", obj = "cube_red", a = "cube_blue", b = "cube_green", frac = "x"}]', "frac"),
])
def test_a_judge_of_the_wrong_type_is_refused_before_any_run(tmp_path, capsys, judge, argument):
    path = _task_file(tmp_path, f"judge = {judge}")
    m = _refusal(path, tmp_path, capsys, "eval", "--suite", str(path), "--runs", "1", "--llm", "scripted",
                 "--out", str(tmp_path / "never"))
    assert m["field"] == "judge" and _argument(m["rest"].removeprefix("checks[0]: ")) == argument
    assert not (tmp_path / "never").exists()


def test_an_object_name_with_escape_sequences_is_printed_escaped(tmp_path, capsys):
    hostile = "cube_\x1b]0;owned\x07red\x1b[2J"
    path = _task_file(tmp_path, 'checks = [{check = "in_box", obj = {select = "nearest", to = "'
                      + hostile.encode("unicode_escape").decode().replace("\\x", "\\u00") + '"}}]')
    m = _refusal(path, tmp_path, capsys)
    assert m["field"] == "checks[0].obj"
    assert "\x1b" not in m["rest"] and "\x07" not in m["rest"]
    assert "\\x1b]0;owned\\x07red\\x1b[2J" in m["rest"]  # the name, visible


def test_the_headless_log_escapes_a_models_names_in_the_read_back():
    import io

    from rvlab import events as ev
    from rvlab.headless import Progress

    hostile = "cube_\x1b]8;;http://x\x07red\x9b2J"
    out = io.StringIO()
    Progress(out)(ev.ProposalReady(0, 0, {"name": "t\x1b[2J", "difficulty": 2, "description": "d",
                                          "checks": [{"check": "beside", "obj": hostile, "ref": "cube_blue",
                                                      "side": "left"}]}))
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and lines[1].startswith("[task 1] reads: ")
    assert not any(c in out.getvalue() for c in "\x1b\x07\x9b")
    assert "cube_\\x1b]8;;http://x\\x07red\\x9b2J" in lines[1]  # the name, visible in the read-back


def test_a_dry_run_on_a_scene_file_that_does_not_parse_is_one_line(tmp_path, capsys):
    scene = tmp_path / "hostile.toml"
    tabletop = (Path(__file__).parents[1] / "scenes" / "tabletop.toml").read_text()
    scene.write_text(tabletop.replace('name = "cube_red"', 'name = "cube_\\u001b[2Jred"', 1))
    code = main(["--home", str(tmp_path / "home"), "solve", "put the blue cube in the box", "--dry-run", "--llm",
                 "scripted", "--scene", str(scene)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "\x1b" not in err, err
    m = re.match(r"^rvlab: error: (?P<file>[^:]+): (?P<field>objects\[\d+\]\.\w+): ", err)
    assert m is not None and (Path(m["file"]), m["field"]) == (scene, "objects[0].name"), err
