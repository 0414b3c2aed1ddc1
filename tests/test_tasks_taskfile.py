"""Task files and suites: the format, and one-line errors that name the file, the task and the field."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rvlab.tasks.suites import list_suites, resolve_suite
from rvlab.tasks.taskfile import TaskFileError, TaskSpec, load_task_file


def write(tmp_path: Path, text: str, name: str = "tasks.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_list_of_tasks_with_file_defaults(tmp_path):
    path = write(tmp_path, '''
name = "mine"
scene = "six_cubes"
seed = 4
[[tasks]]
name = "purple_in_the_middle"
description = "Move cube_purple to 0.5, 0.0."
[[tasks]]
name = "stack_two"
description = "Stack   cube_red on cube_green."
checks = [{check = "on_top", a = "cube_red", b = "cube_green"}]
scene = "tabletop"
seed = 1
difficulty = 3
''')
    tf = load_task_file(path)
    assert tf.name == "mine" and tf.path == path.resolve()
    assert tf.tasks[0] == TaskSpec("purple_in_the_middle", "Move cube_purple to 0.5, 0.0.", scene="six_cubes", seed=4)
    assert tf.tasks[1].checks == [{"check": "on_top", "a": "cube_red", "b": "cube_green"}]
    assert (tf.tasks[1].scene, tf.tasks[1].seed, tf.tasks[1].difficulty) == ("tabletop", 1, 3)
    assert tf.tasks[1].description == "Stack cube_red on cube_green."


def test_a_single_task_and_json(tmp_path):
    single = load_task_file(write(tmp_path, 'name = "blue_in_box"\ndescription = "Put cube_blue in the box"\n'))
    assert [t.name for t in single.tasks] == ["blue_in_box"] and single.tasks[0].checks is None
    listed = load_task_file(write(tmp_path, json.dumps([{"name": "abc", "description": "Lift cube_red"}]), "t.json"))
    assert listed.name == "t" and listed.tasks[0].name == "abc"


@pytest.mark.parametrize("text, message", [
    ('[[tasks]]\nname = "Bad Name"\ndescription = "x"\n', "tasks[0].name: 'Bad Name' must be snake_case"),
    ('[[tasks]]\nname = "abc"\n', "tasks[0] (abc).description: required"),
    ('[[tasks]]\nname = "abc"\ndescription = "x"\ncolour = "red"\n', "unknown field 'colour'; fields are name,"),
    ('[[tasks]]\nname = "abc"\ndescription = "x"\nchecks = "in_box"\n', "tasks[0] (abc).checks: must be a list"),
    ('[[tasks]]\nname = "abc"\ndescription = "x"\ndifficulty = 11\n', "difficulty: must be an integer from 1 to 10"),
    ('[[tasks]]\nname = "abc"\ndescription = "x"\nseed = "three"\n', "seed: must be an integer"),
    ('[[tasks]]\nname = "abc"\ndescription = "x"\n[[tasks]]\nname = "abc"\ndescription = "y"\n', "used twice"),
    ('title = "x"\ntasks = []\n', "unknown top-level field 'title'"),
    ('tasks = []\n', "no tasks in "),
    ('[[tasks]\n', "invalid TOML"),
])
def test_errors_name_the_file_the_task_and_the_field(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(TaskFileError) as info:
        load_task_file(path)
    assert str(path) in str(info.value) and message in str(info.value) and "\n" not in str(info.value)


def test_missing_and_binary_files_are_one_line(tmp_path):
    with pytest.raises(TaskFileError, match="no such task file"):
        load_task_file(tmp_path / "nope.toml")
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(TaskFileError, match="not a text file"):
        load_task_file(tmp_path / "bin.toml")


def test_a_huge_task_file_is_refused_before_it_is_read(tmp_path):
    import tracemalloc

    from rvlab.tasks.taskfile import MAX_TASK_FILE_BYTES

    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as fh:
        fh.truncate(1 << 30)  # 1 GB, sparse: costs no disk, only a read would cost memory
    tracemalloc.start()
    try:
        with pytest.raises(TaskFileError, match="huge.toml") as info:
            load_task_file(huge)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2 * MAX_TASK_FILE_BYTES and f"{1 << 30:,}" in str(info.value)


def test_suites_resolve_by_name_or_path(tmp_path):
    write(tmp_path, '[[tasks]]\nname = "abc"\ndescription = "x"\n', "held_out.toml")
    assert resolve_suite("held_out", tmp_path) == (tmp_path / "held_out.toml").resolve()
    assert resolve_suite(str(tmp_path / "held_out.toml"), tmp_path) == (tmp_path / "held_out.toml").resolve()
    with pytest.raises(TaskFileError, match="unknown suite 'other'; suites are: held_out"):
        resolve_suite("other", tmp_path)
    assert [s.name for s in list_suites(tmp_path)] == ["held_out"]
    assert "offladder" in [s.name for s in list_suites()]  # the shipped held-out suite


@pytest.mark.parametrize("name, text", [
    ("deep.json", "[" * 5000 + "]" * 5000),
    ("deep.toml", "x = " + "[" * 5000 + "]" * 5000),
    ("nested.toml", '[[tasks]]\nname = "abc"\ndescription = "x"\nchecks = [' + "{a = " * 5000 + "1" + "}" * 5000 + "]\n"),
])
def test_a_deeply_nested_task_file_is_one_error_naming_it(tmp_path, name, text):
    path = write(tmp_path, text, name)
    with pytest.raises(TaskFileError, match=rf"{name}: nested more than"):
        load_task_file(path)


@pytest.mark.parametrize("name, text", [
    ("empty.toml", ""), ("blank.json", " \n"), ("empty.json", "{}"), ("list.json", "[]"),
    ("none.toml", "tasks = []\n"), ("only_file_fields.toml", 'name = "mine"\nscene = "tabletop"\n'),
])
def test_a_file_without_tasks_says_so(tmp_path, name, text):
    path = write(tmp_path, text, name)
    with pytest.raises(TaskFileError, match=rf"^no tasks in .*{name}"):
        load_task_file(path)


@pytest.mark.parametrize("field", ["seed", "difficulty"])
def test_a_huge_number_is_refused_and_echoed_short(tmp_path, field):
    path = write(tmp_path, json.dumps({"tasks": [{"name": "abc", "description": "x", field: 10 ** 308}]}), "t.json")
    with pytest.raises(TaskFileError, match=rf"tasks\[0\] \(abc\)\.{field}") as info:
        load_task_file(path)
    assert len(str(info.value).split(str(path))[1]) < 200 and "(309 characters)" in str(info.value)
