"""rvlab.choices is the one list of every closed set of values: settings validation, the CLI's argparse choices,
the Settings screen and the verdict policy all read it, and the messages are what they were."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path
from typing import Literal, get_args, get_origin, get_type_hints

import pytest

import rvlab.choices as choices
from rvlab.config import ConfigError, Settings, load_settings, set_dotted, validate

# The values (and their order, which the messages show) as they were before they moved to rvlab.choices.
EXPECTED = {
    "llm.backend": ("auto", "ollama", "openai", "replay", "scripted"),
    "loop.verdict_policy": ("checks_veto", "checks_only", "critic_only", "both_agree"),
    "loop.scene_reset": ("per_attempt", "per_task", "carry_over"),
    "loop.curriculum_example": ("next_rung", "fixed"),
    "loop.curriculum_fallback": ("ladder", "skip"),
    "loop.curriculum": ("llm", "ladder"),
    "loop.planner_example": ("calls", "matched", "fixed"),
    "loop.request_examples": ("fixed", "similar"),
    "loop.reflection": ("always", "when_checks_fail"),
    "loop.critic": ("when_it_decides", "always", "when_unchecked"),
    "loop.reuse": ("direct", "plan"),
    "eval.engine": ("local", "ray"),
}
DEFAULTS = {"llm.backend": "auto", "loop.verdict_policy": "checks_veto", "loop.scene_reset": "per_attempt",
            "loop.curriculum_example": "next_rung", "loop.curriculum_fallback": "ladder", "loop.curriculum": "llm",
            "loop.planner_example": "calls", "loop.request_examples": "similar", "loop.reflection": "always", "loop.critic": "when_it_decides",
            "loop.reuse": "direct", "eval.engine": "local"}


def _hint(key: str):
    section, name = key.split(".")
    return get_type_hints(type(getattr(Settings(), section)))[name]


def test_every_tuple_is_its_literal() -> None:
    aliases = {name: value for name, value in vars(choices).items() if get_origin(value) is Literal}
    assert len(aliases) >= 15
    pairs = {"Backend": "BACKENDS", "BackendName": "BACKEND_NAMES", "VerdictPolicy": "VERDICT_POLICIES",
             "SceneReset": "SCENE_RESETS", "CurriculumSource": "CURRICULUM_SOURCES",
             "CurriculumExample": "CURRICULUM_EXAMPLES", "CurriculumFallback": "CURRICULUM_FALLBACKS",
             "PlannerExample": "PLANNER_EXAMPLES", "RequestExamples": "REQUEST_EXAMPLES", "ReflectionMode": "REFLECTION_MODES", "ReuseMode": "REUSE_MODES", "CriticMode": "CRITIC_MODES",
             "EvalEngine": "EVAL_ENGINES", "ProposalAction": "PROPOSAL_ACTIONS", "CodeAction": "CODE_ACTIONS",
             "VerdictAction": "VERDICT_ACTIONS", "StoreAction": "STORE_ACTIONS", "Role": "ROLES", "Shell": "SHELLS",
             "NameKind": "NAME_KINDS"}
    assert set(pairs) == set(aliases)
    for alias, values in pairs.items():
        assert getattr(choices, values) == get_args(aliases[alias])
    assert choices.BACKENDS == ("auto",) + choices.BACKEND_NAMES
    assert choices.ROLES == ("curriculum", "planner", "critic", "reflection", "words")
    assert choices.SHELLS == ("bash", "zsh", "fish")


def test_settings_choices_are_unchanged_and_annotate_their_fields() -> None:
    assert choices.SETTING_CHOICES == EXPECTED and list(choices.SETTING_CHOICES) == list(EXPECTED)
    for key, allowed in EXPECTED.items():
        assert get_args(_hint(key)) == allowed, key
        section, name = key.split(".")
        assert getattr(getattr(Settings(), section), name) == DEFAULTS[key]


def test_every_choice_field_is_in_the_table() -> None:
    def walk(obj, prefix=""):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                yield from walk(value, f"{prefix}{f.name}.")
            else:
                yield prefix + f.name, get_type_hints(type(obj))[f.name]

    literal = {key for key, hint in walk(Settings()) if get_origin(hint) is Literal}
    assert literal == set(choices.SETTING_CHOICES)


@pytest.mark.parametrize("key", list(EXPECTED))
def test_validation_messages_are_unchanged(key: str) -> None:
    settings = Settings()
    set_dotted(settings, key, "nope", "test")
    with pytest.raises(ConfigError) as info:
        validate(settings)
    assert str(info.value) == f"{key}: 'nope' is not one of {', '.join(EXPECTED[key])}"
    assert info.value.key == key


def test_choice_values_are_read_as_strings_from_any_layer(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^loop.critic: '5' is not one of when_it_decides, always, when_unchecked$"):
        load_settings({"loop.critic": 5}, environ={}, path=tmp_path / "none.toml")
    settings = load_settings({"loop.curriculum": "ladder"}, environ={"RVLAB_LOOP__CRITIC": "when_unchecked"},
                             path=tmp_path / "none.toml")
    assert settings.loop.curriculum == "ladder" and settings.loop.critic == "when_unchecked"


def test_the_first_bad_choice_in_the_table_is_named() -> None:
    settings = Settings()
    settings.eval.engine = "x"  # type: ignore[assignment]
    settings.loop.curriculum = "x"  # type: ignore[assignment]
    with pytest.raises(ConfigError, match=r"^loop.curriculum: "):
        validate(settings)


def test_cli_critic_and_settings_screen_read_the_same_tuples() -> None:
    from rvlab import completion as completion_module
    from rvlab import config
    from rvlab.agents import critic, llm
    from rvlab.cli import build_parser
    from rvlab.tui.settings_fields import setting_fields

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    llm_flag = next(a for a in parser._actions if a.dest == "llm")
    assert tuple(llm_flag.choices) == choices.BACKENDS
    eval_parser = sub.choices["eval"]
    engine = next(a for a in eval_parser._actions if a.dest == "engine")
    assert tuple(engine.choices) == choices.EVAL_ENGINES
    assert critic.POLICIES is choices.VERDICT_POLICIES and llm.BACKENDS is choices.BACKENDS
    completion = next(a for a in sub.choices["completion"]._actions if a.dest == "shell")
    assert tuple(completion.choices) == choices.SHELLS
    assert config.ROLES is choices.ROLES
    assert completion_module.SHELLS == choices.SHELLS  # completion.py still has its own copy
    fields = {f.key: f.choices for f in setting_fields()}
    for key, allowed in EXPECTED.items():
        assert fields[key] == allowed


def test_choices_imports_nothing_of_rvlab() -> None:
    tree = ast.parse(Path(choices.__file__).read_text(encoding="utf-8"))
    imported = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    imported += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert set(imported) <= {"__future__", "typing"}
