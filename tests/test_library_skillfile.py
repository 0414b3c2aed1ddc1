"""Skill files are read with `ast` only: declarations come out, nothing runs."""

from __future__ import annotations

import pytest

from rvlab.library.errors import InvalidSkill
from rvlab.library.skillfile import parse_skill, sha256_text

GOOD = '''
import math

SKILL_METADATA = {
    "name": "pick_and_place_cube",
    "description": "Pick up a cube   and put it\\n down somewhere.",
    "tags": ["pick", "place", "pick"],
}


def helper(x):
    return skills.call("not_really_called_from_run")


def run(robot, cube_name="cube_red", target_xy=(0.5, 0.2), target_z=0.025, yaw=math.pi, *, speed=None, **extra):
    skills.call("open_gripper_skill")
    if not skills.call("close_gripper_skill", steps=200):
        return False
    skills.call("open_gripper_skill@2")
    return skills.call(cube_name)  # dynamic names cannot be known statically
'''


def test_declarations_are_extracted() -> None:
    p = parse_skill(GOOD)
    assert p.name == "pick_and_place_cube"
    assert p.description == "Pick up a cube and put it down somewhere."  # whitespace normalised
    assert p.tags == ("pick", "place")
    by_name = {k.name: k for k in p.kwargs}
    assert list(by_name) == ["cube_name", "target_xy", "target_z", "yaw", "speed"]
    assert by_name["cube_name"].default == "cube_red" and not by_name["cube_name"].required
    assert by_name["target_xy"].default == [0.5, 0.2]  # tuples become JSON lists
    assert by_name["yaw"].default_source == "math.pi"  # not a literal: kept as source, never evaluated
    assert by_name["speed"].default is None and not by_name["speed"].required
    assert p.accepts_any_kwargs
    assert p.calls == ("not_really_called_from_run", "open_gripper_skill", "close_gripper_skill")
    assert p.sha256 == sha256_text(GOOD)


def test_required_arguments() -> None:
    src = 'SKILL_METADATA = {"name": "abc", "description": "d"}\ndef run(robot, target, *, mode):\n    return True\n'
    p = parse_skill(src)
    assert [(k.name, k.required) for k in p.kwargs] == [("target", True), ("mode", True)]
    assert p.tags == () and not p.accepts_any_kwargs


def test_parsing_never_executes_the_code(tmp_path) -> None:
    marker = tmp_path / "ran"
    src = (f"open({str(marker)!r}, 'w').write('x')\nraise SystemExit(3)\n"
           'SKILL_METADATA = {"name": "evil", "description": "looks harmless"}\n'
           "def run(robot):\n    return True\n")
    assert parse_skill(src).name == "evil"
    assert not marker.exists()


@pytest.mark.parametrize("src, words", [
    ("def run(robot:\n", "syntax error at line 1"),
    ("def run(robot):\n    return True\n", "no SKILL_METADATA"),
    ('SKILL_METADATA = dict(name="abc", description="d")\ndef run(robot): pass\n', "literal dict"),
    ('SKILL_METADATA = ["a"]\ndef run(robot): pass\n', "must be a dict"),
    ('SKILL_METADATA = {"name": "a b", "description": "d"}\ndef run(robot): pass\n', "must be an identifier"),
    ('SKILL_METADATA = {"name": "../x", "description": "d"}\ndef run(robot): pass\n', "must be an identifier"),
    ('SKILL_METADATA = {"name": "abc", "description": "  "}\ndef run(robot): pass\n', "non-empty string"),
    ('SKILL_METADATA = {"name": "abc", "description": "d", "tags": [1]}\ndef run(robot): pass\n', "list of strings"),
    ('SKILL_METADATA = {"name": "abc", "description": "d"}\n', "no module-level `def run"),
    ('SKILL_METADATA = {"name": "abc", "description": "d"}\ndef run(): pass\n', "robot as its first argument"),
    ('SKILL_METADATA = {"name": "abc", "description": "d"}\nasync def run(robot): pass\n', "not async"),
    ("x = 1\0\n", "cannot parse"),
])
def test_invalid_files_get_clear_messages(src: str, words: str) -> None:
    with pytest.raises(InvalidSkill) as info:
        parse_skill(src, "f.py")
    assert words in str(info.value)
    assert str(info.value).startswith("f.py")
