"""An attempt named after a library skill it calls runs as composition, not as a cycle (loop.judging)."""

from __future__ import annotations

from rvlab.agents.skill_validation import validate_skill
from rvlab.loop.judging import attempt_run_name

# The shape the 1.5B model wrote: its SKILL_METADATA name is the library skill it calls.
SAME_NAME = '''
SKILL_METADATA = {"name": "pick_and_place_cube", "description": "Move a cube.", "tags": ["place"]}

def run(robot, cube_name="cube_red", target_xy=[0.4, -0.3]):
    return skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=target_xy)
'''


def test_the_run_name_avoids_every_skill_the_attempt_calls():
    planned = validate_skill(SAME_NAME)
    assert planned.name == "pick_and_place_cube" and planned.calls == ["pick_and_place_cube"]
    assert attempt_run_name(planned) not in planned.calls
    other = validate_skill(SAME_NAME.replace('"name": "pick_and_place_cube"', '"name": "move_one_cube"'))
    assert attempt_run_name(other) == "move_one_cube"


def test_the_attempt_calls_the_library_skill_of_its_own_name_in_the_sandbox():
    from rvlab.config import SandboxSettings
    from rvlab.sandbox.runner import SandboxRunner
    from rvlab.sandbox.sources import DirectorySkillSource, seed_skills_dir
    from rvlab.sim.world import World

    world = World("tabletop")
    runner = SandboxRunner(world, SandboxSettings(), DirectorySkillSource(seed_skills_dir()))
    try:
        planned = validate_skill(SAME_NAME)
        cycle = runner.run(SAME_NAME, {}, planned.name)  # what the loop did before
        assert cycle.ended == "raised" and "composition cycle" in str(cycle.error.to_dict())
        world.reset()
        result = runner.run(SAME_NAME, {}, attempt_run_name(planned))
        assert result.ended == "returned" and result.returned is True, (result.error, result.logs)
        x, y = result.post["objects"]["cube_red"]["position"][:2]
        assert abs(x - 0.4) < 0.01 and abs(y + 0.3) < 0.01
    finally:
        runner.close()
        world.close()
