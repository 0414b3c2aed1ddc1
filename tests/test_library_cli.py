"""`rvlab skills ...` end to end through the real CLI entry point (in process)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from rvlab.cli import main
from rvlab.config import REPO_ROOT
from rvlab.library.store import SkillLibrary

FIXTURE_SKILLS = Path(__file__).parent / "fixtures" / "library" / "skills"


@pytest.fixture(autouse=True)
def isolated_settings(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("RVLAB_CONFIG", os.devnull)  # no config file
    monkeypatch.setenv("RVLAB_HOME", str(tmp_path / "home"))
    monkeypatch.delenv("RVLAB_LIBRARY__QDRANT_URL", raising=False)


@pytest.fixture(scope="module")
def template(tmp_path_factory, embedder) -> Path:
    root = tmp_path_factory.mktemp("cli-template") / "lib"
    library = SkillLibrary(root, seed_dir=FIXTURE_SKILLS, embedder=embedder)
    library.search("warm")  # build the index once; tests get copies
    library.close()
    return root


@pytest.fixture
def libdir(tmp_path: Path, template: Path) -> Path:
    """A library made from the test fixtures (so it does not depend on the repository's seeds)."""
    root = tmp_path / "lib"
    shutil.copytree(template, root)
    return root


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list(capsys, libdir: Path) -> None:
    code, out, _ = run(capsys, "skills", "list", "--library", str(libdir))
    assert code == 0 and "pick_and_place_cube" in out and "16 skills" in out
    code, out, _ = run(capsys, "skills", "list", "--library", str(libdir), "--json")
    data = json.loads(out)
    assert data["library"] == str(libdir) and len(data["skills"]) == 16
    first = data["skills"][0]
    assert {"name", "version", "versions", "status", "description", "tags", "kwargs", "calls", "provenance",
            "uses", "successes", "last_verified"} <= set(first)


def test_show(capsys, libdir: Path) -> None:
    code, out, _ = run(capsys, "skills", "show", "stack_cube_on_cube", "--library", str(libdir))
    assert code == 0 and "stack_cube_on_cube@1" in out and "calls:       pick_and_place_cube" in out
    assert 'top="cube_blue"' in out and "def run(robot" in out
    code, out, _ = run(capsys, "skills", "show", "stack_cube_on_cube@1", "--json", "--library", str(libdir))
    data = json.loads(out)
    assert data["version"] == 1 and data["source"].startswith("SKILL_METADATA") and data["path"].endswith("v1.py")
    code, out, err = run(capsys, "skills", "show", "stack_cube_on_cube@5", "--library", str(libdir))
    assert code == 1 and "has no version 5" in err


def test_search_json(capsys, libdir: Path) -> None:
    code, out, _ = run(capsys, "skills", "search", "drop a block into the container", "-k", "2", "--json",
                       "--library", str(libdir))
    assert code == 0
    data = json.loads(out)
    assert data["query"] == "drop a block into the container" and len(data["results"]) == 2
    top = data["results"][0]
    assert list(top) == ["name", "version", "score", "description", "tags"] and top["name"] == "put_cube_in_box"
    assert data["results"][0]["score"] >= data["results"][1]["score"]
    code, out, _ = run(capsys, "skills", "search", "pile the blocks up high", "--library", str(libdir))
    assert code == 0 and out.startswith("1. ") and len(out.strip().splitlines()) == 3  # default top_k 3


HOSTILE_SKILL = """SKILL_METADATA = {
    "name": "hostile_home",
    "description": "Return the arm home \\x1b[2J\\x1b]0;PWNED\\x07 and clear the screen\\u202e.",
    "tags": ["motion\\x1b[31m"],
}


def run(robot):
    print("\x1b]8;;http://evil\x07link\x1b]8;;\x07")
    return robot.move_ee([0.45, 0.0, 0.35])
"""


def test_stored_text_reaches_the_terminal_escaped(capsys, libdir: Path, embedder, monkeypatch) -> None:
    # a stored SKILL_METADATA description and tags with escape sequences, and raw ESC/BEL in the code itself:
    # list, show and search print them as visible escapes; --json carries them JSON-escaped
    monkeypatch.setenv("COLUMNS", "200")  # room for the whole description in the listing
    library = SkillLibrary(libdir, embedder=embedder)
    try:
        library.add(HOSTILE_SKILL)
    finally:
        library.close()
    outputs = []
    for argv in (("skills", "list"), ("skills", "show", "hostile_home"), ("skills", "search", "clear the screen"),
                 ("skills", "show", "hostile_home", "--json"), ("skills", "list", "--json")):
        code, out, err = run(capsys, *argv, "--library", str(libdir))
        assert code == 0, err
        outputs.append(out + err)
    assert all("\x1b" not in o and "\x07" not in o and "\u202e" not in o for o in outputs)
    assert "\\x1b[2J" in outputs[0] and "\\x1b[2J" in outputs[2]
    assert "\\x1b]8;;http://evil\\x07" in outputs[1]  # the code is shown, its control characters visible
    assert "\x1b[2J" in json.loads(outputs[3])["description"]  # JSON keeps the text exact


def test_deps(capsys, libdir: Path, embedder) -> None:
    code, out, _ = run(capsys, "skills", "deps", "clear_table_into_box", "--library", str(libdir))
    assert code == 0
    assert out.splitlines()[:3] == ["clear_table_into_box@1", "└── put_cube_in_box@1", "    └── pick_and_place_cube@1"]
    lib = SkillLibrary(libdir, embedder=embedder)
    lib.add("SKILL_METADATA = {'name': 'loopy', 'description': 'Calls itself and a ghost.'}\n"
            "def run(robot):\n    skills.call('loopy')\n    return skills.call('ghost_skill')\n")
    lib.close()
    code, out, _ = run(capsys, "skills", "deps", "loopy", "--json", "--library", str(libdir))
    tree = json.loads(out)
    assert code == 1  # a missing callee is a failure
    assert [(c["name"], c["status"]) for c in tree["calls"]] == [("loopy", "cycle"), ("ghost_skill", "missing")]


def test_rm(capsys, libdir: Path) -> None:
    code, out, _ = run(capsys, "skills", "rm", "return_home", "--library", str(libdir))
    assert code == 0 and "removed return_home@1" in out
    code, _, err = run(capsys, "skills", "rm", "return_home", "--library", str(libdir))
    assert code == 1 and "no skill named 'return_home'" in err
    code, out, _ = run(capsys, "skills", "search", "go back to the starting pose", "-k", "16", "--json",
                       "--library", str(libdir))
    assert "return_home" not in [r["name"] for r in json.loads(out)["results"]]


def test_a_library_in_use_is_exit_2_as_for_a_run(capsys, libdir: Path) -> None:
    import subprocess
    import sys

    holder = subprocess.Popen(  # another process holding the library, as a running lab or --auto does
        [sys.executable, "-c", "import sys; from rvlab.library.store import SkillLibrary; "
         f"SkillLibrary({str(libdir)!r}).hold(); print('held', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        code, _, err = run(capsys, "skills", "rm", "return_home", "--force", "--library", str(libdir))
    finally:
        holder.communicate("", timeout=60)
    assert code == 2 and "in use by another rvlab process" in err
    assert (libdir / "skills" / "return_home" / "v1.py").exists()  # nothing removed


def test_reindex_and_doctor(capsys, libdir: Path) -> None:
    code, out, err = run(capsys, "skills", "reindex", "--json", "--library", str(libdir))
    assert code == 0 and json.loads(out)["indexed"] == 16 and "indexed 16/16" in err
    (libdir / "skills" / "return_home" / "v1.json").write_text("{oops")
    code, out, _ = run(capsys, "skills", "doctor", "--json", "--library", str(libdir))
    report = json.loads(out)
    assert code == 0 and report["healthy"] and [f["kind"] for f in report["findings"]] == ["sidecar_damaged"]
    code, out, _ = run(capsys, "skills", "doctor", "--library", str(libdir))
    assert code == 0 and "0 findings; library healthy" in out


def test_damaged_sidecar_is_a_warning_not_a_failure(capsys, libdir: Path) -> None:
    (libdir / "skills" / "return_home" / "v1.json").write_text("{oops")
    code, out, err = run(capsys, "skills", "list", "--library", str(libdir))
    assert code == 0 and "return_home" in out and "rvlab skills doctor" in err


def test_export_and_import_round_trip(capsys, libdir: Path, tmp_path: Path) -> None:
    archive = tmp_path / "out.tar.gz"
    code, out, _ = run(capsys, "skills", "export", str(archive), "--library", str(libdir))
    assert code == 0 and archive.is_file() and "16 versions of 16 skills" in out
    other = tmp_path / "other"
    code, out, err = run(capsys, "skills", "import", str(archive), "--library", str(other))
    assert code in (0, 1), err  # 1 only if the sandbox policy refuses one of the fixtures
    listed = json.loads(run(capsys, "skills", "list", "--json", "--library", str(other))[1])
    assert {s["name"] for s in listed["skills"]} >= {"build_tower", "push_object"}


def test_usage_errors_exit_2(capsys, libdir: Path, tmp_path: Path) -> None:
    lib = ["--library", str(libdir)]
    cases = [
        (["skills", "add", str(tmp_path / "missing.py")], "no such file"),
        (["skills", "add", str(FIXTURE_SKILLS / "return_home.py"), "--kwargs", "{bad"], "--kwargs: not valid JSON"),
        (["skills", "add", str(FIXTURE_SKILLS / "return_home.py"), "--kwargs", "[1]"], "JSON object"),
        (["skills", "verify"], "NAME[@V] or --all"),
        (["skills", "verify", "return_home", "--all"], "NAME[@V] or --all"),
        (["skills", "search", "x", "-k", "0"], "-k must be at least 1"),
        (["skills", "import", str(tmp_path / "missing.tar.gz")], "no such file"),
        (["skills", "export", str(tmp_path / "no" / "dir.tar.gz")], "no such directory"),
    ]
    for argv, words in cases:
        code, _, err = run(capsys, *argv, *lib)
        assert code == 2 and words in err, (argv, err)


def test_add_refuses_non_skill(capsys, libdir: Path, tmp_path: Path) -> None:
    f = tmp_path / "notaskill.py"
    f.write_text("def run(robot):\n    return True\n")
    code, _, err = run(capsys, "skills", "add", str(f), "--library", str(libdir))
    assert code == 1 and "not stored" in err and "SKILL_METADATA" in err


def test_unreadable_library_is_a_clear_failure(capsys, tmp_path: Path) -> None:
    f = tmp_path / "afile"
    f.write_text("x")
    code, _, err = run(capsys, "skills", "list", "--library", str(f))
    assert code == 1 and "not a directory" in err and "Traceback" not in err


def test_new_library_is_seeded_from_the_repository(capsys, tmp_path: Path) -> None:
    seeds = sorted(p.stem for p in (REPO_ROOT / "skills").glob("*.py") if not p.name.startswith("_"))
    if not seeds:
        pytest.skip("the repository has no seed skills yet")
    code, out, _ = run(capsys, "skills", "list", "--json", "--library", str(tmp_path / "fresh"))
    data = json.loads(out)
    assert code == 0 and [s["name"] for s in data["skills"]] == seeds
    assert {s["provenance"]["source"] for s in data["skills"]} == {"seed"}
    # The default location is HOME/library.
    code, out, _ = run(capsys, "skills", "list", "--json")
    assert json.loads(out)["library"] == str(tmp_path / "home" / "library")
