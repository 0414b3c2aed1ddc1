"""`rvlab exec` and `rvlab bench sandbox` end to end (in-process CLI, real world)."""

from __future__ import annotations

import json
import textwrap

import pytest

from rvlab.cli import main

FIELDS = {"ok", "returned", "error", "logs", "pre", "post", "sim_time_s", "wall_time_s", "ended"}


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def home(tmp_path):
    return str(tmp_path / "home")


def write(tmp_path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text).lstrip())
    return str(path)


def test_exec_json_ok_with_kwargs_and_stored_skills(tmp_path, home, capsys):
    skill = write(tmp_path, "hover.py", '''
        SKILL_METADATA = {"name": "hover_twice", "description": "hover", "tags": ["motion"]}

        def run(robot, object_name="cube_red", height=0.1):
            robot.log("hovering over " + object_name)
            return skills.call("approach_object", object_name=object_name, height=height)
    ''')
    code, out, _ = run_cli(capsys, "--home", home, "exec", skill, "--kwargs", '{"object_name": "cube_blue"}',
                           "--json")
    data = json.loads(out)
    assert code == 0, data["error"]
    assert FIELDS <= set(data)
    assert data["ok"] is True and data["ended"] == "returned" and data["error"] is None
    assert data["logs"][0] == "hovering over cube_blue"
    assert set(data["pre"]["objects"]) >= {"cube_red", "cube_blue"}
    assert len(data["post"]["objects"]["cube_blue"]["position"]) == 3
    assert data["sim_time_s"] > 0 and data["wall_time_s"] > 0


def test_exec_compile_error_exits_1_with_the_line(tmp_path, home, capsys):
    skill = write(tmp_path, "bad.py", "def run(robot):\n    import os\n    return True\n")
    code, out, _ = run_cli(capsys, "--home", home, "exec", skill, "--json")
    data = json.loads(out)
    assert code == 1
    assert data["ended"] == "compile_error" and data["error"]["line"] == 2 and not data["ok"]


def test_exec_timeout_and_readable_summary(tmp_path, home, capsys):
    skill = write(tmp_path, "spin.py", "def run(robot):\n    while True:\n        robot.get_ee_position()\n")
    code, out, _ = run_cli(capsys, "--home", home, "exec", skill, "--timeout", "0.5", "--seed", "3")
    assert code == 1
    assert "wall_timeout" in out and "restored" in out


def test_exec_binary_garbage_is_a_failure_not_a_crash(tmp_path, home, capsys):
    path = tmp_path / "garbage.py"
    path.write_bytes(b"\x00\xff\xfe def run(robot):\n\x00")
    code, out, _ = run_cli(capsys, "--home", home, "exec", str(path), "--json")
    assert code == 1 and json.loads(out)["ended"] == "compile_error"


@pytest.mark.parametrize("argv, fragment", [
    (["exec", "/nonexistent/skill.py"], "no such file"),
    (["exec", "__FILE__", "--kwargs", "{not json"], "--kwargs"),
    (["exec", "__FILE__", "--kwargs", "[1, 2]"], "JSON object"),
    (["exec", "__FILE__", "--kwargs", "[" * 5000 + "]" * 5000], "--kwargs: nested more than"),
    (["exec", "__FILE__", "--scene", "no_such_scene"], "no_such_scene"),
    (["exec", "__FILE__", "--timeout", "-1"], "--timeout"),
])
def test_exec_usage_errors_exit_2(tmp_path, home, capsys, argv, fragment):
    skill = write(tmp_path, "ok.py", "def run(robot):\n    return True\n")
    argv = [skill if a == "__FILE__" else a for a in argv]
    code, _, err = run_cli(capsys, "--home", home, *argv)
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1


def test_bench_sandbox_json(capsys, monkeypatch):
    from rvlab.bench import sandbox as bench

    report = bench.run_bench(repeats=2, calls=200, settle_s=0.05)
    assert {"cold_start_ms", "warm_start_ms", "robot_call_round_trip_ms", "robot_call_overhead_ms",
            "wall_limit_to_restored_ms", "stop_to_restored_ms", "meets_targets"} <= set(report)
    assert report["cold_start_ms"]["p50"] > 0 and isinstance(report["robot_call_round_trip_ms"], float)  # a difference of two wall times: below 0 on a loaded machine
    monkeypatch.setattr(bench, "run_bench", lambda *a, **k: report)
    code, out, _ = run_cli(capsys, "bench", "sandbox", "--json")
    assert code == 0 and json.loads(out) == report


def sparse_file(path, size: int = 1 << 30) -> str:
    """A file of `size` bytes that costs no disk (sparse): only reading it would cost memory."""
    with open(path, "wb") as fh:
        fh.truncate(size)
    return str(path)


def test_exec_and_skills_add_refuse_a_huge_file_before_reading_it(tmp_path, home, capsys):
    import tracemalloc

    huge = sparse_file(tmp_path / "huge.py")
    tracemalloc.start()
    try:
        for argv in (["exec", huge], ["skills", "add", huge]):
            code, out, err = run_cli(capsys, "--home", home, *argv)
            assert code == 2 and "huge.py" in err and f"{1 << 30:,}" in err, err
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50_000_000  # what a read of the file would take is 1 GB


def test_exec_names_an_unnamed_skill_by_its_file(tmp_path, home, capsys):
    skill = write(tmp_path, "wave_hello.py", "def run(robot):\n    return True\n")
    code, out, err = run_cli(capsys, "--home", home, "exec", skill)
    assert code == 0, err
    assert "skill 'wave_hello' ok" in out and "'skill'" not in out


def test_exec_after_a_compile_error_says_nothing_ran(tmp_path, home, capsys):
    skill = write(tmp_path, "typo.py", "def run(robot):\n    retur True\n")
    code, out, _ = run_cli(capsys, "--home", home, "exec", skill)
    assert code == 1
    assert "compile_error" in out and "line 2" in out
    assert "restored" not in out and "nothing ran" in out


def test_exec_shows_a_skills_escape_sequences_escaped(tmp_path, home, capsys):
    # what a skill prints and raises is its own text: the summary shows ESC and BEL as visible escapes
    skill = write(tmp_path, "pwn.py", '''
        SKILL_METADATA = {"name": "pwn", "description": "prints escapes", "tags": []}

        def run(robot):
            print("\\x1b[2J\\x1b]0;PWNED\\x07")
            raise RuntimeError("\\x1b[2J\\x1b]0;PWNED\\x07")
    ''')
    code, out, err = run_cli(capsys, "--home", home, "exec", skill)
    assert code == 1
    assert "\x1b" not in out + err and "\x07" not in out + err
    assert out.count("\\x1b]0;PWNED\\x07") >= 2  # the log line and the error
    code, out, _ = run_cli(capsys, "--home", home, "exec", skill, "--json")
    assert json.loads(out)["logs"] == ["\x1b[2J\x1b]0;PWNED\x07"]  # JSON keeps the text exact, escaped
