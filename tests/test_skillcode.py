"""rvlab.skillcode: one model of a skill's code, read once, and one skill-name rule that every consumer applies.

The consumers (library.skillfile, sandbox.policy / sandbox.validation / sandbox.sources, agents.naming, the
lab's store dialog) used to read skill code and check names each their own way; these tests hold them to the
same answers: a name one of them accepts, every other accepts too, and each reads the same declarations.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
from test_tui_support import async_test

from rvlab import skillcode
from rvlab.skillcode import SKILL_NAME_RE, SKILL_NAME_RULE, CodeUnparsable, parse_code, set_metadata, valid_skill_name

ROOT = Path(__file__).resolve().parent.parent

GOOD = textwrap.dedent('''\
    import math

    SKILL_METADATA = {
        "name": "stack_cubes",
        "description": "Set one cube on top of another.",
        "tags": ["stack", "cube"],
    }


    def helper(x):
        return skills.call("open_gripper_skill@2")


    def run(robot, top="cube_red", xy=(0.5, 0.2), yaw=math.pi, *, height=0.05, mode, **kwargs):
        skills.call("pick_and_place_cube", cube_name=top, target_xy=list(xy), **kwargs)
        return skills.call("open_gripper_skill") and helper(1)
''')

ACCEPTED = ["abc", "stack_cubes", "put_cube_in_box", "a1_", "abc_", "a" * 60, "pick_and_place_cube", "x2y"]
REFUSED = ["", "a", "ab", "a" * 61, "Abc", "stackCubes", "_abc", "1abc", "ab-c", "abc def", "abc\n", "../x",
           "ünï_name", "stack cubes!"]


def skill(name: str) -> str:
    """GOOD named `name` (a JSON string is a Python string literal too)."""
    return GOOD.replace('"stack_cubes"', json.dumps(name))


# ---- the model ----------------------------------------------------------------------------------------------


def test_parse_reads_metadata_signature_calls_and_spans() -> None:
    code = parse_code(GOOD)
    assert (code.name, code.description, code.tags) == ("stack_cubes", "Set one cube on top of another.",
                                                        ("stack", "cube"))
    assert (code.metadata_span.start, code.metadata_span.end) == (3, 7)
    assert (code.run_span.start, code.run_span.end) == (14, 16)
    run = code.run
    assert run is not None and run.robot == "robot" and run.accepts_any and not run.is_async and run.returns_value
    assert run.keywords == ("top", "xy", "yaw", "height", "mode")
    by_name = {p.name: p for p in run.params}
    assert by_name["top"].literal == "cube_red" and by_name["top"].is_literal
    assert by_name["xy"].literal == (0.5, 0.2) and by_name["xy"].default_source == "(0.5, 0.2)"
    assert not by_name["yaw"].is_literal and by_name["yaw"].default_source == "math.pi"  # never evaluated
    assert by_name["mode"].required and not by_name["height"].required
    # every literal skills.call, breadth first (helper's return is as shallow as run's first statement and comes
    # first; run's `return ... and ...` is a level deeper); `called` drops version pins and repeats
    assert [c.target for c in code.calls] == ["open_gripper_skill@2", "pick_and_place_cube", "open_gripper_skill"]
    assert code.called == ("open_gripper_skill", "pick_and_place_cube")
    call = code.calls[1]
    assert call.line == 15 and call.keywords == ("cube_name", "target_xy", None) and call.positional == 1


def test_parsing_never_executes_anything(tmp_path) -> None:
    marker = tmp_path / "ran"
    source = f"open({str(marker)!r}, 'w').write('x')\nraise SystemExit(3)\n" + GOOD
    assert parse_code(source).name == "stack_cubes"
    assert not marker.exists()


def test_declarations_keep_their_statements_for_a_consumers_own_walk() -> None:
    import ast

    code = parse_code('x = "cube_rde"; SKILL_METADATA = {"name": "abc", "description": "d"}\ndef run(robot):\n    pass\n')
    inside = [n.value for n in ast.walk(code.metadata.node) if isinstance(n, ast.Constant)]
    assert sorted(inside) == ["abc", "d", "description", "name"]  # not "cube_rde", on the same line
    assert code.run.node in code.tree.body and not code.run.returns_value


def test_unparsable_code_says_why_and_where() -> None:
    with pytest.raises(CodeUnparsable) as info:
        parse_code("def run(robot:\n")
    assert isinstance(info.value.error, SyntaxError) and info.value.line == 1
    assert isinstance(info.value, ValueError)  # callers that expect ValueError (skill_signature) still get one


def test_duplicates_are_kept_and_both_readings_named() -> None:
    source = ('SKILL_METADATA = {"name": "first_one", "description": "d", "tags": []}\n'
              'SKILL_METADATA = {"name": "last_one", "description": "d", "tags": []}\n'
              "def run(robot, a=1):\n    return True\n"
              "def run(robot, b=2):\n    return True\n")
    code = parse_code(source)
    assert code.metadata.name == "first_one"  # what set_metadata rewrites and the store-time naming reads
    assert code.bound_metadata.name == "last_one"  # what the module binds: what the policy validates
    assert [r.keywords for r in code.runs] == [("a",), ("b",)]
    assert code.run.keywords == ("b",)  # the sandbox calls the last definition


def test_computed_or_odd_metadata_is_recorded_not_guessed() -> None:
    computed = parse_code('SKILL_METADATA = dict(name="abc")\ndef run(robot):\n    return True\n')
    assert not computed.metadata.is_literal and computed.metadata.mapping is None and computed.name is None
    listed = parse_code('SKILL_METADATA = ["abc"]\ndef run(robot):\n    return True\n')
    assert listed.metadata.is_literal and listed.metadata.mapping is None
    annotated = parse_code('SKILL_METADATA: dict = {"name": "abc", "description": "d"}\ndef run(robot): pass\n')
    assert annotated.metadata is None and annotated.metadata_decls[0].annotated
    chained = parse_code('A = SKILL_METADATA = {"name": "abc", "description": "d"}\ndef run(robot): pass\n')
    assert chained.metadata.chained and chained.name == "abc"
    no_run = parse_code('async def run(robot):\n    return True\n')
    assert no_run.run is None and no_run.runs[0].is_async


def test_set_metadata_rewrites_only_the_metadata_lines() -> None:
    out = set_metadata(GOOD, name="stack_cube", description="Stack it.", tags=["stack"])
    code = parse_code(out)
    assert (code.name, code.description, code.tags) == ("stack_cube", "Stack it.", ("stack",))
    before, after = GOOD.splitlines(), out.splitlines()
    assert before[:2] == after[:2] and before[7:] == after[code.metadata_span.end:]
    assert set_metadata(GOOD) == GOOD  # nothing to change
    assert set_metadata("def run(robot):\n    return True\n", name="abc") == "def run(robot):\n    return True\n"
    with pytest.raises(ValueError):
        set_metadata('SKILL_METADATA = dict(name="abc")\ndef run(robot): pass\n', name="abc")


def test_every_layer_uses_the_one_rewrite() -> None:
    """The loop renames with agents.naming.set_metadata and the doctor replays library.restore's: one function,
    so a copy the doctor rebuilds is byte-identical to what was stored."""
    from rvlab.agents import naming
    from rvlab.library import restore

    assert naming.set_metadata is restore.set_metadata is skillcode.set_metadata


# ---- the one name rule -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ACCEPTED)
def test_the_rule_accepts(name: str) -> None:
    assert valid_skill_name(name) and SKILL_NAME_RE.match(name)


@pytest.mark.parametrize("name", REFUSED + [None, 3, b"abc"])
def test_the_rule_refuses(name: object) -> None:
    assert not valid_skill_name(name)


def test_the_rule_in_words_matches_the_pattern() -> None:
    assert "3-60 characters" in SKILL_NAME_RULE and "lower case" in SKILL_NAME_RULE
    assert valid_skill_name("a" * 3) and not valid_skill_name("a" * 2)
    assert valid_skill_name("a" * 60) and not valid_skill_name("a" * 61)


def test_every_seed_and_fixture_skill_name_passes() -> None:
    """Today's stored and recorded names: the rule must not disown any of them."""
    files = sorted((ROOT / "skills").glob("*.py")) + sorted((ROOT / "tests/fixtures/library/skills").glob("*.py"))
    assert len(files) > 10
    for path in files:
        code = parse_code(path.read_text(encoding="utf-8"))
        assert valid_skill_name(code.name), (path, code.name)
        assert valid_skill_name(path.stem), path


@pytest.mark.parametrize("name", ACCEPTED + REFUSED)
def test_every_consumer_agrees_on_a_name(name: str) -> None:
    from rvlab.agents import naming
    from rvlab.library.errors import InvalidSkill
    from rvlab.library.skillfile import parse_skill, valid_name
    from rvlab.sandbox.policy import skill_name_of
    from rvlab.sandbox.validation import validate_skill_source

    ok = valid_skill_name(name)
    source = skill(name)
    assert parse_code(source).name == name
    # the library stores it, or refuses it
    assert valid_name(name) == ok
    try:
        stored = parse_skill(source).name == name
    except InvalidSkill as exc:
        stored = False
        assert SKILL_NAME_RULE in str(exc)
    assert stored == ok
    # the sandbox policy's validation flags it, or not; a run goes by it, or by the default
    flagged = [p for p in validate_skill_source(source) if "SKILL_METADATA['name']" in p]
    assert (not flagged) == ok, flagged
    assert (skill_name_of(source, "fallback_name") == name) == ok
    # the store-time naming keeps it (planner validation completes metadata with it), or replaces it
    assert (naming.task_specific(name, [], []) != naming.NOT_A_NAME) == ok
    completed = parse_code(naming.complete_metadata(source, "learned_skill", "Do it.")).name
    assert (completed == name) == ok and valid_skill_name(completed)


def test_a_name_the_planner_gets_is_one_the_library_stores() -> None:
    """Whatever name a model writes, the planner's validation passes on a name that the library accepts."""
    from rvlab.agents import naming
    from rvlab.library.skillfile import parse_skill

    for name in ACCEPTED + REFUSED:
        completed = naming.complete_metadata(skill(name), "learned_skill", "Do it.")
        assert valid_skill_name(parse_skill(completed).name), name


def test_a_directory_source_offers_only_skill_names(tmp_path) -> None:
    from rvlab.sandbox.sources import DirectorySkillSource

    for stem in ("stack_cubes", "Stack", "ab", "abc"):
        (tmp_path / f"{stem}.py").write_text(skill(stem if valid_skill_name(stem) else "abc"), encoding="utf-8")
    source = DirectorySkillSource(tmp_path)
    assert source.names() == ["abc", "stack_cubes"]
    assert source.source("Stack") is None and source.source("../abc") is None and source.source("abc")


@async_test
async def test_the_store_dialog_accepts_exactly_what_the_rule_accepts() -> None:
    from textual.app import App
    from textual.widgets import Static

    from rvlab.tui.screens.store import StoreModal

    decisions: list = []
    app = App()
    async with app.run_test() as pilot:
        for name in [n for n in ACCEPTED + REFUSED if n == n.strip()]:  # the dialog strips what is typed
            modal = StoreModal(name, "Stack cubes.", ["stack"])
            app.push_screen(modal, decisions.append)
            await pilot.pause()
            modal.action_store()
            await pilot.pause()
            if app.screen is modal:  # refused: the dialog says what is allowed and stays open
                assert not valid_skill_name(name), name
                assert SKILL_NAME_RULE in str(modal.query_one("#s-problems", Static).render())
                modal.action_skip()
                await pilot.pause()
                assert decisions[-1].action == "skip"
            else:
                assert valid_skill_name(name), name
                assert decisions[-1].action == "store" and decisions[-1].name == name
