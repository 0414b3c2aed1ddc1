"""`NAME` / `NAME@V` references: a string that is no skill name is refused with the one name rule, worded
where the rule is (`rvlab.skillcode.SKILL_NAME_RULE`), so the message cannot drift from what is accepted."""

from __future__ import annotations

import os

import pytest

from rvlab.library.errors import SkillNotFound
from rvlab.library.refs import parse_ref
from rvlab.skillcode import SKILL_NAME_RULE, valid_skill_name

# each breaks one part of the rule: upper case, a leading digit, too short, too long, a hyphen, empty
NOT_NAMES = ["Move_To", "1move", "ab", "a" * 61, "move-to", ""]


@pytest.mark.parametrize("ref", NOT_NAMES + [f"{n}@2" for n in NOT_NAMES[:2]])
def test_a_reference_that_is_no_skill_name_says_the_rule(ref):
    assert not valid_skill_name(ref.partition("@")[0])
    with pytest.raises(SkillNotFound) as info:
        parse_ref(ref)
    message = str(info.value)
    assert message == f"{ref!r} is not a skill name: a name is {SKILL_NAME_RULE}; give NAME or NAME@VERSION"
    assert "letters, digits and underscores" not in message  # the old wording allowed upper case


def test_the_rule_in_words_matches_the_rule():
    assert SKILL_NAME_RULE == "3-60 characters, lower case letters, digits and _, starting with a letter"
    # the edges the words name are the edges the pattern has
    assert valid_skill_name("abc") and valid_skill_name("a" * 60) and valid_skill_name("a_1")
    assert not any(valid_skill_name(n) for n in NOT_NAMES)


def test_names_that_pass_the_rule_parse():
    assert parse_ref("move_to_position") == ("move_to_position", None)
    assert parse_ref("move_to_position@v3") == ("move_to_position", 3)


def test_the_cli_prints_the_rule(tmp_path, capsys, monkeypatch):
    from rvlab.cli import main

    for name in [n for n in os.environ if n.startswith("RVLAB_")]:
        monkeypatch.delenv(name)
    assert main(["--home", str(tmp_path / "home"), "skills", "show", "Move_To"]) == 2  # a usage error
    assert SKILL_NAME_RULE in capsys.readouterr().err
