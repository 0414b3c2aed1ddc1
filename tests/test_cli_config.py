"""`rvlab config` (the file, the layers, the effective settings), RVLAB_CONFIG naming a missing file, and
`--json` given before the subcommand (issue 16)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path


def rvlab(tmp_path: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if not k.startswith("RVLAB_")}
    base |= {"XDG_CONFIG_HOME": str(tmp_path / "config"), "RVLAB_HOME": str(tmp_path / "home")}
    return subprocess.run([sys.executable, "-m", "rvlab", *args], capture_output=True, text=True, timeout=120,
                          env=base | (env or {}))


def test_config_shows_the_file_each_layer_and_where_each_value_came_from(tmp_path: Path) -> None:
    config = tmp_path / "mine.toml"
    config.write_text('[loop]\ntasks = 5\nretries = 2\n[llm]\nopenai_api_key = "sk-secret"\n')
    env = {"RVLAB_CONFIG": str(config), "RVLAB_LOOP__RETRIES": "4", "RVLAB_LLM__MODEL": "m-env"}
    out = rvlab(tmp_path, "config", "--json", "--tasks", "7", env=env)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["config_file"] == str(config) and doc["config_file_exists"] and doc["config_file_from"] == "RVLAB_CONFIG"
    layers = {layer["layer"]: layer for layer in doc["layers"]}
    assert list(layers) == ["defaults", "file", "environment", "flags"]
    assert layers["file"]["values"] == {"loop.tasks": 5, "loop.retries": 2, "llm.openai_api_key": "***"}
    assert layers["environment"]["values"]["loop.retries"] == {"variable": "RVLAB_LOOP__RETRIES", "value": "4"}
    assert layers["flags"]["values"]["loop.tasks"] == {"flag": "--tasks", "value": 7}
    rows = doc["settings"]
    assert rows["loop.tasks"] == {"value": 7, "from": "flags", "default": 9}
    assert rows["loop.retries"]["value"] == 4 and rows["loop.retries"]["from"] == "environment"
    assert rows["llm.model"] == {"value": "m-env", "from": "environment", "default": "qwen2.5-coder:1.5b"}
    assert rows["llm.openai_api_key"]["value"] == "***" and "sk-secret" not in out.stdout
    assert rows["loop.top_k"]["from"] == "default"
    text = rvlab(tmp_path, "config", env=env)  # the same as text
    assert text.returncode == 0, text.stderr
    assert f"config file: {config}" in text.stdout
    assert "loop.retries = \"4\"  (RVLAB_LOOP__RETRIES)" in text.stdout
    assert "sk-secret" not in text.stdout


def test_config_without_a_file_says_the_defaults_apply(tmp_path: Path) -> None:
    out = rvlab(tmp_path, "config")
    assert out.returncode == 0, out.stderr
    first = out.stdout.splitlines()[0]
    assert first.startswith("config file: ") and "rvlab.toml (not found: the defaults apply)" in first


def test_rvlab_config_naming_a_missing_file_is_an_error(tmp_path: Path) -> None:
    missing = tmp_path / "typo.toml"
    for args in (["config"], ["--auto", "--llm", "scripted"], ["scene", "list"]):
        out = rvlab(tmp_path, *args, env={"RVLAB_CONFIG": str(missing)})
        assert out.returncode == 2, out.stderr
        (line,) = out.stderr.strip().splitlines()
        assert line.startswith(f"rvlab: error: RVLAB_CONFIG={missing}: no such file") and out.stdout == ""
    out = rvlab(tmp_path, "scene", "list", env={"RVLAB_CONFIG": os.devnull})  # the way to read no file
    assert out.returncode == 0, out.stderr


def test_json_before_the_subcommand_is_honoured(tmp_path: Path) -> None:
    for args in (["--json", "scene", "list"], ["--json", "skills", "list"], ["--json", "config"]):
        out = rvlab(tmp_path, *args)
        assert out.returncode == 0, (args, out.stderr)
        json.loads(out.stdout)  # exactly one JSON document
    out = rvlab(tmp_path, "scene", "list")
    assert not out.stdout.lstrip().startswith("{")  # without it: text
