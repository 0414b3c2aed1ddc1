"""The curriculum's example answer: the ladder's next rung for this scene (a small-model lever) or fixed."""

import json
import re

from rvlab.agents.curriculum import TaskProposal, build_prompt, parse_proposal
from rvlab.sim.world import World


def _example(prompt: str) -> dict:
    lines = prompt.split("## Example answer", 1)[1].strip().splitlines()
    return json.loads(next(line for line in lines if line.startswith("{")))


def test_example_is_the_next_rung_and_valid_for_the_scene():
    with World("tabletop") as world:
        obs = world.observation()
    first = _example(build_prompt(obs))
    assert first["name"] == "place_cube_at_spot" and first["difficulty"] == 1
    second = _example(build_prompt(obs, completed=["place_cube_at_spot"]))
    assert second["name"] == "put_cube_in_box"
    later = _example(build_prompt(obs, completed=["place_cube_at_spot", "put_cube_in_box"],
                                  failed=[("stack_two_cubes", "missed")]))
    assert later["name"] == "line_of_three_cubes"  # failed tasks are revisited after untried ones
    # the example itself passes the curriculum's own validation (real names, free targets, sound checks)
    proposal, problems = parse_proposal(json.dumps(second), obs, ["place_cube_at_spot"])
    assert proposal is not None, problems


def test_fixed_example_mode():
    with World("tabletop") as world:
        obs = world.observation()
    fixed = _example(build_prompt(obs, completed=["place_cube_at_spot"], example_mode="fixed"))
    assert fixed["name"] == "stack_two_cubes"
    assert re.search(r"cube_\w+", fixed["description"])


class _Stubborn:
    """An LLM that always proposes the same invalid task (what the 1.5B model did in a real run)."""

    name = "fake"

    def complete(self, role, messages, **kw):
        from rvlab.agents.llm.base import LLMResponse

        text = '{"name": "x", "description": "stack cube_purple", "success_criteria": "", "checks": ' \
               '[{"check": "on_top", "a": "cube_purple", "b": "cube_red"}], "difficulty": 3, "required_skills": []}'
        return LLMResponse(text, 10, 10, 0.0, "fake", "fake")

    def describe(self):
        return "fake"


def test_invalid_replies_fall_back_to_the_ladder_and_say_so():
    from rvlab.agents.curriculum import Curriculum
    from rvlab.config import load_settings

    with World("tabletop") as world:
        obs = world.observation()
    settings = load_settings(environ={}, path=None)
    result = Curriculum(_Stubborn(), settings).propose(obs)
    assert result.fallback and result.proposal.source == "ladder"
    assert result.proposal.name == "place_cube_at_spot" and len(result.rejected) == 3
    settings.loop.curriculum_fallback = "skip"
    result = Curriculum(_Stubborn(), settings).propose(obs)
    assert result.proposal is None and not result.fallback


def test_planner_example_matches_the_kind_of_task():
    from rvlab.agents.ladder import LADDER
    from rvlab.agents.planner import build_prompt, choose_example

    with World("tabletop") as world:
        obs = world.observation()
    kinds = {}
    for name, build in LADDER:
        proposal = build(obs, ["cube_red", "cube_green", "cube_blue", "cube_yellow"], name)
        if proposal is not None:
            kinds[name] = choose_example(TaskProposal.from_dict(proposal))
    assert kinds["place_cube_at_spot"] == "place" and kinds["put_cube_in_box"] == "box"
    assert kinds["stack_two_cubes"] == "stack" and kinds["line_of_three_cubes"] == "line"
    assert kinds["pyramid_of_three_cubes"] == "line"
    place = {"checks": [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1]}]}
    task = TaskProposal.from_dict({"name": "t", "description": "d", "checks": place["checks"]})
    assert choose_example(task, "fixed") == "stack"
    text = build_prompt(task, obs)
    assert '"name": "place_cube_at"' in text and '"name": "stack_cubes"' not in text


LADDER_DONE = ["place_cube_at_spot", "put_cube_in_box", "stack_two_cubes", "line_of_three_cubes",
               "pyramid_of_three_cubes", "sort_cubes_by_colour", "l_shape_of_three_cubes", "square_of_four_cubes",
               "staircase_of_cubes"]


def test_past_the_ladder_the_example_is_a_new_composite_that_fits_the_scene_and_is_no_easier():
    from rvlab.agents.curriculum import validate_proposal, proposal_from_data

    for scene in ("tabletop", "six_cubes"):
        with World(scene) as world:
            obs = world.observation()
        seen = set()
        for seed in range(5):
            prompt = build_prompt(obs, completed=LADDER_DONE, example_seed=seed, min_difficulty=8)
            example = _example(prompt)
            assert "when unsure, answer with exactly this" in prompt
            assert example["name"] not in LADDER_DONE and example["difficulty"] >= 8
            assert any(c["check"] in ("stack", "in_box", "aligned") for c in example["checks"])
            proposal, problems = proposal_from_data(example)
            assert proposal is not None and validate_proposal(proposal, obs, LADDER_DONE) == [], (scene, seed)
            seen.add(example["description"])
        assert len(seen) >= 4  # each ask (seed) gets another composite


def test_when_no_composite_is_hard_enough_the_example_is_only_the_format():
    with World("tabletop") as world:
        obs = world.observation()
    prompt = build_prompt(obs, completed=LADDER_DONE, min_difficulty=10)  # four cubes cannot make a 10
    assert "(the format to follow; your task must be new" in prompt
