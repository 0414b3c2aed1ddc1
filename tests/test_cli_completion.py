"""`rvlab completion bash|zsh|fish` (issue 16): scripts generated from the argparse tree; the bash one is
exercised in a real bash, the way bash's programmable completion calls it."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rvlab.cli import build_parser
from rvlab.completion import bash_script, fish_script, tree, zsh_script


def script(shell: str) -> str:
    out = subprocess.run([sys.executable, "-m", "rvlab", "completion", shell], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


def complete_in_bash(text: str, words: list[str], env: dict[str, str] | None = None) -> list[str]:
    """COMPREPLY for the command line `words` (the last one being completed)."""
    array = " ".join(f"'{w}'" for w in words)
    program = f"{text}\nCOMP_WORDS=({array}); COMP_CWORD={len(words) - 1}; _rvlab_complete; " \
              'printf "%s\\n" "${COMPREPLY[@]}"'
    out = subprocess.run(["bash", "--norc", "-c", program], capture_output=True, text=True, timeout=60,
                         cwd="/", env=env)
    assert out.returncode == 0, out.stderr
    return [w for w in out.stdout.splitlines() if w]


@pytest.mark.skipif(shutil.which("bash") is None, reason="bash is not installed")
def test_bash_completes_commands_actions_options_and_choices() -> None:
    text = script("bash")
    assert set(complete_in_bash(text, ["rvlab", ""])) >= {"scene", "skills", "eval", "config", "completion"}
    assert complete_in_bash(text, ["rvlab", "skills", "re"]) == ["restore", "reindex"]
    assert complete_in_bash(text, ["rvlab", "--llm", ""]) == ["auto", "ollama", "openai", "replay", "scripted"]
    # an option's value is skipped when finding the subcommand path
    options = complete_in_bash(text, ["rvlab", "--home", "/tmp", "skills", "rm", "--"])
    assert "--force" in options and "--json" not in options
    words = complete_in_bash(text, ["rvlab", "completion", ""])
    assert [w for w in words if not w.startswith("-")] == ["bash", "zsh", "fish"]  # no file names


def test_zsh_and_fish_scripts_cover_the_same_tree() -> None:
    root = tree(build_parser())
    assert "bashcompinit" in script("zsh") and bash_script(root) in zsh_script(root)
    runs = [line for line in script("zsh").splitlines()
            if re.search(r"(^|&&|;)\s*compinit\b", line) and not line.lstrip().startswith(("print", "#"))]
    assert runs == []  # the user's ~/.zshrc runs compinit, once; the script only says so when it is missing
    fish = script("fish")
    assert fish == fish_script(root)
    assert "complete -c rvlab -n 'test (__rvlab_path) = \"skills\"' -a 'restore'" in fish
    assert "complete -c rvlab -n 'test (__rvlab_path) = \"skills rm\"' -l force" in fish
    assert "-l llm -x -a 'auto ollama openai replay scripted'" in fish


@pytest.mark.skipif(shutil.which("bash") is None, reason="bash is not installed")
def test_skill_scene_and_suite_values_complete_the_names_rvlab_has(tmp_path) -> None:
    home = tmp_path / "home"
    for name in ("stack_cube", "place_row"):  # what the listing reads: a library's skill directories with code
        (home / "library" / "skills" / name).mkdir(parents=True)
        (home / "library" / "skills" / name / "v1.py").write_text("def run(robot):\n    return True\n")
    (home / "library" / "skills" / "no_code_yet").mkdir()
    (home / "library" / "skills" / "stray.txt").write_text("not a skill")
    env = {**os.environ, "RVLAB_HOME": str(home), "RVLAB_CONFIG": os.devnull,
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    text = script("bash")
    assert complete_in_bash(text, ["rvlab", "skills", "show", ""], env) == ["place_row", "stack_cube"]
    assert complete_in_bash(text, ["rvlab", "skills", "deps", "st"], env) == ["stack_cube"]
    assert set(complete_in_bash(text, ["rvlab", "--auto", "--scene", ""], env)) == {
        "tabletop", "six_cubes", "cubes_and_cylinders", "workshop"}
    assert complete_in_bash(text, ["rvlab", "scene", "show", "six"], env) == ["six_cubes"]
    assert {"offladder", "relational", "goals"} <= set(complete_in_bash(text, ["rvlab", "eval", "--suite", ""], env))
    assert complete_in_bash(text, ["rvlab", "eval", "--suite", "/et"], env) == ["/etc"]  # a path still works
    fish = fish_script(tree(build_parser()))
    assert "-l scene -r -a '(command rvlab completion --names scenes 2>/dev/null)'" in fish
