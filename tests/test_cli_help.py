"""Every option and argument of every command has help text (issue 16: --kwargs, --scene, --seed, --json,
--runs, --jobs, --out, -k had none)."""

from __future__ import annotations

import argparse
from typing import Iterator

from rvlab.cli import build_parser


def walk(parser: argparse.ArgumentParser, path: str) -> Iterator[tuple[str, argparse.Action]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from walk(sub, f"{path} {name}")
        else:
            yield path, action


def test_every_option_has_help() -> None:
    actions = list(walk(build_parser(), "rvlab"))
    assert len(actions) > 150  # the walk reached the subcommands
    missing = [f"{path} {'/'.join(a.option_strings) or a.dest}" for path, a in actions
               if not a.help or a.help == argparse.SUPPRESS]
    assert missing == [], missing


def test_scene_help_says_a_path_works() -> None:
    for path, action in walk(build_parser(), "rvlab"):
        if "--scene" in action.option_strings:
            assert "path" in action.help, path
