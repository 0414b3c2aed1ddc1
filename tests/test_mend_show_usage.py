"""`rvlab skills show` with a malformed NAME[@V] is a usage error (exit 2, one line naming the argument and the
skill-name rule); a well-formed name the library does not hold keeps exit 1."""

from __future__ import annotations

import os

from rvlab.cli import main
from rvlab.skillcode import SKILL_NAME_RULE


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
