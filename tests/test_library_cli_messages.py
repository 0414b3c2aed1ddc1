"""One-line messages of the skills commands for bad input, and a listing that fits the terminal (issue 16)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from rvlab.cli import main
from rvlab.skillcode import SKILL_NAME_RULE


@pytest.fixture(autouse=True)
def isolated(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("RVLAB_CONFIG", os.devnull)
    monkeypatch.setenv("RVLAB_HOME", str(tmp_path / "home"))


def one_error(capsys, code: int, expected: int = 2) -> str:
    out = capsys.readouterr()
    assert code == expected, out.err
    (line,) = out.err.strip().splitlines()
    assert line.startswith("rvlab: error: ") and out.out == ""
    return line


def test_search_with_an_empty_query_says_so(capsys) -> None:
    for query in ("", "   "):
        assert "QUERY is empty" in one_error(capsys, main(["skills", "search", query]))


def test_import_of_a_file_that_is_not_an_archive(tmp_path: Path, capsys) -> None:
    bogus = tmp_path / "notes.txt"
    bogus.write_text("[scene\nnot an archive\n")
    line = one_error(capsys, main(["skills", "import", str(bogus)]))
    assert str(bogus) in line and "not a tar archive" in line


def test_skills_list_fits_the_terminal_width(capsys, monkeypatch) -> None:
    for columns in (80, 120):
        monkeypatch.setenv("COLUMNS", str(columns))
        assert main(["skills", "list"]) == 0
        lines = capsys.readouterr().out.splitlines()
        rows = lines[:-1]  # the last line is the count
        assert len(rows) > 2 and all(len(r) <= columns for r in rows), (columns, max(map(len, rows)))
        assert any(len(r) > columns - 10 for r in rows[1:])  # the description uses the room there is


# ---- skills show: a malformed NAME[@V] is a usage error (exit 2), an unknown well-formed one exit 1 ----

def _clean_env(monkeypatch):
    for name in [n for n in os.environ if n.startswith("RVLAB_")]:
        monkeypatch.delenv(name)


def test_a_malformed_name_is_a_usage_error(tmp_path, capsys, monkeypatch):
    _clean_env(monkeypatch)
    for bad in ("Move_To", "ab", "stack/cubes", "stack_cubes@x"):
        assert main(["--home", str(tmp_path / "home"), "skills", "show", bad]) == 2, bad
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("rvlab: error: NAME[@V]: ") and repr(bad) in err, err
    assert main(["--home", str(tmp_path / "home"), "skills", "show", "Move_To"]) == 2
    assert SKILL_NAME_RULE in capsys.readouterr().err


def test_an_unknown_well_formed_name_keeps_exit_1(tmp_path, capsys, monkeypatch):
    _clean_env(monkeypatch)
    assert main(["--home", str(tmp_path / "home"), "skills", "show", "no_such_skill"]) == 1
    err = capsys.readouterr().err
    assert "no_such_skill" in err and "usage" not in err.lower()
