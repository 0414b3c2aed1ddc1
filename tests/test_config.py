"""Layered settings: defaults < rvlab.toml < RVLAB_* environment < CLI flags, with errors naming the key."""

from pathlib import Path

import pytest

from rvlab.cli import build_parser, settings_overrides
from rvlab.config import ConfigError, load_settings


def test_defaults(tmp_path: Path):
    s = load_settings(environ={}, path=tmp_path / "none.toml")
    assert s.llm.backend == "auto" and s.loop.retries == 3
    assert s.llm.roles["planner"].temperature == 0.25 and s.llm.roles["planner"].max_tokens == 1500
    assert s.llm.roles["critic"].temperature == 0.1 and s.llm.roles["critic"].max_tokens == 300


def test_layers_override_in_order(tmp_path: Path):
    cfg = tmp_path / "rvlab.toml"
    cfg.write_text('[llm]\nmodel = "from-file"\nbackend = "ollama"\n[loop]\ntop_k = 5\n'
                   '[llm.roles.planner]\ntemperature = 0.4\n')
    s = load_settings(environ={}, path=cfg)
    assert (s.llm.model, s.llm.backend, s.loop.top_k, s.llm.roles["planner"].temperature) == ("from-file", "ollama", 5, 0.4)
    env = {"RVLAB_LLM__MODEL": "from-env", "RVLAB_LOOP__TOP_K": "2", "RVLAB_HOME": str(tmp_path / "h"),
           "OLLAMA_HOST": "10.0.0.1:1234"}
    s = load_settings(environ=env, path=cfg)
    assert (s.llm.model, s.loop.top_k) == ("from-env", 2)
    assert s.home_dir == tmp_path / "h" and s.library_dir == tmp_path / "h" / "library"
    assert s.llm.ollama_host == "http://10.0.0.1:1234"
    s = load_settings({"llm.model": "from-flag", "loop.top_k": None}, environ=env, path=cfg)
    assert (s.llm.model, s.loop.top_k) == ("from-flag", 2)


def test_errors_name_the_setting(tmp_path: Path):
    cfg = tmp_path / "rvlab.toml"
    cfg.write_text("[loop]\nretries = 'many'\n")
    with pytest.raises(ConfigError, match=r"rvlab.toml: loop.retries: expected an integer"):
        load_settings(environ={}, path=cfg)
    cfg.write_text("[lop]\n")
    with pytest.raises(ConfigError, match=r"unknown setting 'lop'; allowed: eval, home, library, llm"):
        load_settings(environ={}, path=cfg)
    with pytest.raises(ConfigError, match=r"environment RVLAB_LOOP__RETRYS: unknown setting 'loop.retrys'; allowed in loop: .*retries"):
        load_settings(environ={"RVLAB_LOOP__RETRYS": "2"}, path=tmp_path / "none.toml")
    with pytest.raises(ConfigError, match=r"llm.backend: 'gpt' is not one of auto, ollama"):
        load_settings({"llm.backend": "gpt"}, environ={}, path=tmp_path / "none.toml")
    cfg.write_text("[llm\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_settings(environ={}, path=cfg)


def test_home_before_or_after_the_subcommand():
    parser = build_parser()
    for argv in (["--home", "/x", "scene", "list"], ["scene", "list", "--home", "/x"], ["scene", "--home", "/x", "list"]):
        args = parser.parse_args(argv)
        assert settings_overrides(args)["home"] == "/x", argv


def test_a_deeply_nested_config_is_a_config_error(tmp_path: Path):
    cfg = tmp_path / "rvlab.toml"
    cfg.write_text("[llm]\nstop = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ConfigError, match="rvlab.toml: nested more than"):
        load_settings(environ={}, path=cfg)
    with pytest.raises(ConfigError, match="stop: not a JSON array of strings: nested more than"):
        load_settings(environ={"RVLAB_LLM__ROLES__PLANNER__STOP": "[" * 5000 + "]" * 5000}, path=tmp_path / "no.toml")


def test_a_seed_is_a_number_a_layout_can_be_read_back_from(tmp_path: Path):
    assert load_settings({"sim.seed": 4294967295}, environ={}, path=tmp_path / "none.toml").sim.seed == 4294967295
    for seed in (-1, 10 ** 300):
        with pytest.raises(ConfigError, match=r"sim.seed: .* must be a layout seed from 0 to 4294967295") as info:
            load_settings({"sim.seed": seed}, environ={}, path=tmp_path / "none.toml")
        assert len(str(info.value)) < 200
