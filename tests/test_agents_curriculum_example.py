"""The curriculum's example answer: the ladder's next rung for this scene (a small-model lever) or fixed."""

import json
import re

from rvlab.agents.curriculum import build_prompt, parse_proposal
from rvlab.sim.world import World


def _example(prompt: str) -> dict:
    block = prompt.split("## Example answer", 1)[1].strip().split("\n", 1)[0]
    return json.loads(block)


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
