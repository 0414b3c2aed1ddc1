"""`planner.example_keywords` parses an example once per text: a prompt build asks it for every example, and
an example rewritten in the user's prompt dir (here a temp dir) is read and parsed afresh."""

from __future__ import annotations

from rvlab import config
from rvlab.agents import planner, prompts


def test_example_keywords_follow_a_rewritten_example(tmp_path, monkeypatch):
    monkeypatch.setattr(config, "config_dir", lambda: tmp_path)
    examples = tmp_path / "prompts" / "examples"
    examples.mkdir(parents=True)
    path = examples / "place.py"
    path.write_text("def run(robot, cube_name='cube_red', target_xy=[0.5, 0.0]):\n    return True\n")
    assert planner.example_keywords("place") == ("cube_name", "target_xy")
    path.write_text("def run(robot, cube_name='cube_red'):\n    return True\n")  # same second, maybe same mtime
    assert planner.example_keywords("place") == ("cube_name",)
    path.write_text("def run(robot, cube_name=:\n")
    assert planner.example_keywords("place") == ()


def test_example_keywords_parse_each_text_once(monkeypatch):
    parsed: list[str] = []
    real = planner.parse_code
    monkeypatch.setattr(planner, "parse_code", lambda source: parsed.append(source) or real(source))
    planner._run_keywords.cache_clear()
    first = [planner.example_keywords(name) for name in planner.EXAMPLES]
    again = [planner.example_keywords(name) for name in planner.EXAMPLES]
    assert first == again and all(first)
    assert sorted(parsed) == sorted({prompts.load_example(name) for name in planner.EXAMPLES})
