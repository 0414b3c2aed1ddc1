"""Bad input is refused before the first task: one line naming the option, exit 2, no traceback, no run
directory (issue 16). The library lock is covered in test_library_integrity.py."""

from __future__ import annotations

import http.server
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest


def rvlab(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("RVLAB_")}
    env["XDG_CONFIG_HOME"] = str(tmp_path / "config")  # no user rvlab.toml
    return subprocess.run([sys.executable, "-m", "rvlab", "--home", str(tmp_path / "home"), *args],
                          capture_output=True, text=True, timeout=120, env=env)


def refused(out: subprocess.CompletedProcess, *words: str) -> str:
    """The one error line of a refused command; asserts exit 2, nothing on stdout, no traceback."""
    assert out.returncode == 2, (out.returncode, out.stderr[-2000:])
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rvlab: error: "), out.stderr
    assert out.stdout == ""
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


def no_run_started(tmp_path: Path) -> None:
    runs = tmp_path / "home" / "runs"
    assert not runs.exists() or not any(runs.iterdir())


def test_unknown_scene_name(tmp_path: Path) -> None:
    line = refused(rvlab(tmp_path, "--auto", "--llm", "scripted", "--scene", "nowhere"), "--scene", "'nowhere'")
    assert "tabletop" in line and "path" in line  # what is allowed, and that a path works
    no_run_started(tmp_path)


def test_broken_scene_file_given_by_path(tmp_path: Path) -> None:
    scene = tmp_path / "broken.toml"
    scene.write_text("[scene\nname = 1\n")
    refused(rvlab(tmp_path, "--auto", "--llm", "scripted", "--scene", str(scene)), "--scene", str(scene),
            "not valid TOML")
    missing = tmp_path / "missing.toml"
    refused(rvlab(tmp_path, "--auto", "--llm", "scripted", "--scene", str(missing)), "--scene", "not found")
    no_run_started(tmp_path)


def test_eval_checks_the_scene_before_any_run(tmp_path: Path) -> None:
    refused(rvlab(tmp_path, "eval", "--llm", "scripted", "--scene", "nowhere", "--out", str(tmp_path / "ev")),
            "--scene")
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize("args, words", [
    (["--auto", "--tasks", "-1"], ["--tasks: -1 must be at least 1"]),
    (["--auto", "--tasks", "0"], ["--tasks: 0 must be at least 1"]),
    (["eval", "--tasks", "-1"], ["--tasks: -1 must be at least 1"]),
    (["--auto", "--min-success", "2"], ["--min-success: 2", "between 0 and 1"]),
    (["--auto", "--min-success", "-0.5"], ["--min-success: -0.5"]),
    (["--auto", "--retries", "0"], ["--retries: 0 must be at least 1"]),
])
def test_numbers_out_of_range(tmp_path: Path, args: list[str], words: list[str]) -> None:
    refused(rvlab(tmp_path, *args, "--llm", "scripted"), *words)
    no_run_started(tmp_path)


def test_a_bad_number_in_the_config_file_names_the_setting(tmp_path: Path) -> None:
    config = tmp_path / "config" / "rvlab"
    config.mkdir(parents=True)
    (config / "rvlab.toml").write_text("[loop]\ntasks = 0\n")
    refused(rvlab(tmp_path, "--auto", "--llm", "scripted"), "loop.tasks: 0 must be at least 1")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_qdrant_url_that_answers_nothing(tmp_path: Path) -> None:
    url = f"http://127.0.0.1:{_free_port()}"
    line = refused(rvlab(tmp_path, "--auto", "--llm", "scripted", "--qdrant-url", url), "--qdrant-url", url,
                   "no Qdrant server answers")
    assert "embedded" in line  # the way out
    no_run_started(tmp_path)


def test_a_qdrant_url_that_is_not_qdrant(tmp_path: Path) -> None:
    class NotQdrant(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802
            body = b"<html>hello</html>"
            self.send_response(200)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), NotQdrant)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}"
        refused(rvlab(tmp_path, "--auto", "--llm", "scripted", "--qdrant-url", url), "not as a Qdrant server")
    finally:
        server.shutdown()
    no_run_started(tmp_path)


def test_the_pybullet_banner_is_not_printed(tmp_path: Path) -> None:
    out = rvlab(tmp_path, "scene", "show", "tabletop", "--json")
    assert out.returncode == 0, out.stderr
    assert "pybullet build time" not in out.stdout + out.stderr
    assert out.stdout.lstrip().startswith("{")


def test_the_lab_refuses_a_task_file_that_cannot_start_before_it_opens(tmp_path: Path) -> None:
    tasks = tmp_path / "tasks.toml"
    tasks.write_text('scene = "nowhere"\n[[tasks]]\nname = "red_in_box"\ndescription = "put cube_red in the box"\n')
    line = refused(rvlab(tmp_path, "--task-file", str(tasks), "--llm", "scripted"), str(tasks), "scene")
    assert "the lab needs a terminal" not in line  # refused for the file, before the terminal is looked at
    assert not (tmp_path / "home" / "runs").exists()
