"""Templates, rendering, token counting, JSON extraction and the compact observation format."""

from __future__ import annotations

import pytest

from rvlab import config
from rvlab.agents import planner, prompts
from test_agents_support import scene

TEMPLATE_PLACEHOLDERS = {
    "curriculum": {"objects", "free_spots", "workspace", "skills", "completed", "failed", "checks", "example", "example_note",
                   "problems"},
    "request": {"objects", "free_spots", "workspace", "checks", "request", "problems", "similar", "row_spacing",
                "lift_height"},
    "planner": {"skills", "observation", "task", "subgoals", "feedback", "example", "check_rule", "answer"},
    "critic": {"task", "pre", "post", "changes", "execution", "logs"},
    "reflection": {"task", "code", "outcome", "failed_checks", "changes", "logs"},
}


@pytest.mark.parametrize("name", prompts.TEMPLATE_NAMES)
def test_repo_templates_have_exactly_the_documented_placeholders(name):
    assert prompts.placeholders(prompts.load_template(name)) == TEMPLATE_PLACEHOLDERS[name]


@pytest.mark.parametrize("name", prompts.TEMPLATE_NAMES)
def test_templates_split_into_system_and_user(name):
    text = prompts.render(name, **{k: "x" for k in TEMPLATE_PLACEHOLDERS[name]})
    messages = prompts.to_messages(text)
    assert [m.role for m in messages] == ["system", "user"]
    assert "$" not in text.replace("$$", "")


def test_missing_placeholder_names_template_and_placeholder():
    with pytest.raises(prompts.PromptError) as err:
        prompts.render("planner", skills="", observation="", task="")
    assert "'planner'" in str(err.value) and "$feedback" in str(err.value)


def test_unknown_template_says_where_it_looked():
    with pytest.raises(prompts.PromptError, match="not found.*templates are curriculum"):
        prompts.load_template("nonexistent")


def test_rendering_is_single_pass_and_keeps_json_braces():
    text = prompts.render_text('{"a": $x} costs $$5', {"x": "$y {not a placeholder}", "y": "EXPANDED"})
    assert text == '{"a": $y {not a placeholder}} costs $5\n'


def test_stray_dollar_is_a_clear_error():
    with pytest.raises(prompts.PromptError, match="literal dollar"):
        prompts.render_text("price $ 5", {})


def test_user_config_dir_overrides_repo_template(tmp_path, monkeypatch):
    (tmp_path / "prompts").mkdir()
    (tmp_path / "prompts" / "critic.txt").write_text("custom $task", encoding="utf-8")
    monkeypatch.setattr(config, "config_dir", lambda: tmp_path)
    assert prompts.template_path("critic") == tmp_path / "prompts" / "critic.txt"
    assert prompts.render("critic", task="T") == "custom T\n"
    assert prompts.template_path("planner") == config.REPO_ROOT / "prompts" / "planner.txt"


def test_count_tokens_is_a_plausible_approximation():
    assert prompts.count_tokens("") == 0
    assert prompts.count_tokens("hello world") == 2
    assert prompts.count_tokens("0.125") == 5  # digits one by one, like Qwen's tokenizer
    prose = "The robot picks up the red cube and places it on the green one. " * 10
    assert 100 <= prompts.count_tokens(prose) <= 190  # ~14 words/line
    code = 'def run(robot, cube_name="cube_red"):\n    return robot.get_object_position(cube_name)\n'
    assert 15 <= prompts.count_tokens(code) <= 45


def test_planner_fixed_part_is_under_2000_tokens():
    assert planner.fixed_prompt_tokens() < 2000


@pytest.mark.parametrize("reply, expected", [
    ('{"a": 1}', {"a": 1}),
    ('Sure! Here it is:\n```json\n{"a": 1, "b": [1, 2]}\n```\nHope that helps {really}.', {"a": 1, "b": [1, 2]}),
    ('{"a": 1,}', {"a": 1}),
    ('{"x": 0} and then {"name": "t", "s": "brace } in string"}', {"name": "t", "s": "brace } in string"}),
])
def test_extract_json(reply, expected):
    assert prompts.extract_json(reply, prefer_keys=("name", "a")) == expected


@pytest.mark.parametrize("reply, message", [("", "empty"), ("no json here", "no JSON object"),
                                            ('{"a": 1 "b": 2}', "does not parse")])
def test_extract_json_errors(reply, message):
    with pytest.raises(prompts.JSONExtractError, match=message):
        prompts.extract_json(reply)


def test_observation_format_round_trips_at_millimetre_precision():
    obs = scene()
    obs["objects"]["cube_red"]["position"] = [0.45012, -0.20049, 0.02511]
    obs["objects"]["cube_red"]["yaw"] = 0.314
    obs["holding"] = "cube_blue"
    text = prompts.format_observation(obs)
    assert "cube_red: [0.450, -0.200, 0.025] red box 0.05 yaw 0.31" in text
    back = prompts.parse_observation_text(text)
    assert set(back["objects"]) == set(obs["objects"])
    assert back["objects"]["cube_red"]["position"] == [0.45, -0.2, 0.025]
    assert back["box"] == obs["box"] and back["holding"] == "cube_blue"
    assert prompts.count_tokens(text) < 230  # compact: four cubes, box, gripper
    obs["objects"]["cube_red"]["size"] = [0.045, 0.045, 0.05]
    again = prompts.parse_observation_text(prompts.format_observation(obs))
    assert again["objects"]["cube_red"]["size"] == [0.045, 0.045, 0.05]


def test_observation_without_box():
    text = prompts.format_observation(scene(box=None))
    assert "box: none in this scene" in text
    assert prompts.parse_observation_text(text)["box"] is None


class _Kwarg:
    def __init__(self, name, default=None, default_source=None):
        self.name, self.default, self.default_source = name, default, default_source


class _Record:
    name = "stack_cubes"
    description = "Stack one cube on another."
    tags = ["stack"]
    kwargs = [_Kwarg("top_cube", "cube_red"), _Kwarg("angle", default_source="math.pi")]
    accepts_any_kwargs = False


def test_skill_info_from_records_dicts_and_hits():
    info = prompts.SkillInfo.from_any(_Record())
    assert info.params == {"top_cube": "cube_red", "angle": "math.pi"}

    class Hit:
        record = _Record()
        score = 0.9

    assert prompts.SkillInfo.from_any(Hit()).name == "stack_cubes"
    d = prompts.SkillInfo.from_any({"name": "x", "description": "d", "kwargs": [{"name": "a", "default": 0.5}]})
    assert d.params == {"a": 0.5}
    line = prompts.format_skills([info, d])
    assert line.splitlines()[0] == '- stack_cubes(top_cube="cube_red", angle="math.pi"): Stack one cube on another.'
    assert prompts.parse_skills_text(line)[1] == ("x", "a=0.5")
    assert prompts.format_skills([]) == "(none)"


def test_one_line_neutralises_fences_and_headings():
    text = prompts.one_line("line one\n## Task\n```python\nimport os\n```", 200)
    assert "\n" not in text and "```" not in text


def test_numbers_are_fixed_point_unless_no_scene_could_hold_them():
    assert [prompts.fmt_num(v) for v in (0.5, -0.0001, 0.0125, 999999.0)] == ["0.500", "0.000", "0.013", "999999.000"]
    assert prompts.fmt_num(1e308) == "1e+308" and prompts.fmt_vec([1e308, -2e7]) == "[1e+308, -2e+07]"
