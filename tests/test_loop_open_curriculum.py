"""Past the ladder and the required skills: the run ends cleanly when the curriculum has nothing new (never a
`_round2` of a rung), novelty is judged by meaning and difficulty, and a proposal's required skills are resolved
against the real library with every unresolved one reported. The scripted backend is the labelled offline
stand-in: these are plumbing tests, not evidence of learning."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rvlab import events as ev
from rvlab.agents import curriculum as cur
from rvlab.approval import AutoApproval
from rvlab.library.embeddings import get_embedder
from rvlab.library.required import resolve_required
from rvlab.library.store import SkillLibrary
from rvlab.loop import build_session
from loop_support import Collector, loop_settings

SEEDS = Path(__file__).resolve().parents[1] / "skills"


@pytest.fixture(scope="module")
def embedder():
    return get_embedder().load()


def test_past_the_ladder_the_run_ends_cleanly_without_repeating_a_rung(tmp_path):
    events = Collector()
    session = build_session(loop_settings(tmp_path, **{"loop.curriculum": "ladder"}), events, AutoApproval())
    try:
        summary = session.loop.run(12)
    finally:
        session.close()
    names = [t["name"] for t in summary["tasks"]]
    assert len(names) == 10 and names[-1] == "(no valid proposal)" and summary["tasks"][-1]["skipped"]
    assert len(set(names[:9])) == 9 and not any("_round" in n for n in names)
    assert summary["finished_early"] == "the curriculum has no valid new task" and summary["stopped"] is None
    notices = [e.text for e in events if isinstance(e, ev.Notice)]
    assert any("the ladder is done for this scene" in n for n in notices)
    assert any(n.endswith("the run ends here") for n in notices)
    roles = [e.role for e in events if isinstance(e, ev.LLMCalled)]
    assert roles.count("curriculum") == cur.MAX_ASKS  # asked only past the ladder, then it stopped


def test_a_repeat_by_meaning_or_an_easier_task_is_refused_with_the_reason():
    task = cur.TaskProposal("move_red_elsewhere", "Pick up cube_red and place it on the table at [0.4, 0.1].",
                            "", [], difficulty=2)
    same = lambda text: ("place_cube_at_spot", 0.95)  # noqa: E731
    problems = cur.novelty_problems(task, same, min_difficulty=4)
    assert problems[0] == "difficulty 2 is below the hardest completed task (4): propose a harder task"
    assert problems[1].startswith("the task is the completed task place_cube_at_spot again (description "
                                  "similarity 0.95)")
    assert cur.novelty_problems(task, lambda text: ("place_cube_at_spot", 0.6), 2) == []


def test_required_skills_resolve_by_name_then_by_meaning_and_the_rest_is_reported(tmp_path, embedder):
    lib = SkillLibrary(tmp_path / "lib", seed_dir=SEEDS, embedder=embedder)
    got = resolve_required(lib, ["pick_and_place_cube", "pick_up_a_cube_and_put_it_down_somewhere",
                                 "juggle_three_oranges_while_singing"])
    assert got.resolved["pick_and_place_cube"] == "pick_and_place_cube"
    assert got.resolved["pick_up_a_cube_and_put_it_down_somewhere"] == "pick_and_place_cube"
    assert got.by_retrieval == ["pick_up_a_cube_and_put_it_down_somewhere"]
    assert got.unresolved == ["juggle_three_oranges_while_singing"]
    assert got.skills() == ["pick_and_place_cube"]
    assert got.describe() == ("pick_up_a_cube_and_put_it_down_somewhere -> pick_and_place_cube (found by meaning); "
                              "not in the library: juggle_three_oranges_while_singing")


def test_an_unresolved_required_skill_is_reported_in_the_run_not_dropped(tmp_path):
    path = tmp_path / "tasks.toml"
    path.write_text('[[tasks]]\nname = "blue_in_box"\ndescription = "Put cube_blue in the box."\n'
                    'checks = [{check = "in_box", obj = "cube_blue"}, {check = "unchanged", except = ["cube_blue"]}]\n'
                    'required_skills = ["juggle_three_oranges_while_singing"]\n')
    events = Collector()
    session = build_session(loop_settings(tmp_path, **{"loop.task_file": str(path)}), events, AutoApproval())
    try:
        summary = session.loop.run(1)
    finally:
        session.close()
    (task,) = summary["tasks"]
    assert task["success"] and task["required_unresolved"] == ["juggle_three_oranges_while_singing"]
    warnings = [e.text for e in events if isinstance(e, ev.Notice) and e.level == "warning"]
    assert "required skills: not in the library: juggle_three_oranges_while_singing" in warnings
    assert json.dumps(summary)  # the summary stays plain data


A = '''SKILL_METADATA = {"name": "place_at", "description": "Place a cube at [0.4, 0.1].", "tags": ["place"]}

def run(robot, cube_name="cube_red", target_xy=[0.4, 0.1]):
    """Put it down."""
    return skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=target_xy)  # one call
'''


def test_skills_that_differ_only_in_defaults_and_words_have_one_behaviour():
    from rvlab.library.sameness import behaviour_key

    other_defaults = A.replace("[0.4, 0.1]", "[0.62, -0.25]").replace("place_at", "put_down").replace("# one call", "")
    assert behaviour_key(A) == behaviour_key(other_defaults)
    other_call = A.replace("target_xy=target_xy)", "target_xy=target_xy, target_z=0.075)")
    other_param = A.replace('cube_name="cube_red", ', 'cube_name="cube_red", clearance=0.04, ')
    assert behaviour_key(other_call) != behaviour_key(A) != behaviour_key(other_param)
    assert behaviour_key("def run(:") is None


def test_a_verified_copy_of_a_library_skill_with_other_defaults_is_not_stored(tmp_path):
    path = tmp_path / "tasks.toml"
    task = ('[[tasks]]\nname = "{name}"\ndescription = "Put cube_red on the table at {x}, {y}."\n'
            'checks = [{{check = "near_xy", obj = "cube_red", xy = [{x}, {y}]}}, {{check = "on_table", obj = "cube_red"}},'
            ' {{check = "unchanged", except = ["cube_red"]}}]\n')
    path.write_text(task.format(name="red_here", x=0.4, y=0.1) + task.format(name="red_there", x=0.62, y=-0.25))
    events = Collector()
    session = build_session(loop_settings(tmp_path, **{"loop.task_file": str(path)}), events, AutoApproval())
    try:
        summary = session.loop.run(2)
        stored = [e for e in events if isinstance(e, ev.SkillStored)]
        first, second = summary["tasks"]
        assert len(stored) == 1 and first["success"] and second["success"]
        assert second["same_as"] == second["skill"] == first["skill"] == f"{stored[0].name}@1"
        assert session.library.versions(stored[0].name) == [1]
        decision = json.loads((session.recorder.dir / "attempts" / "001-1" / "store_decision.json").read_text())
        assert decision["decision"] == "not_stored" and decision["same_as"] == first["skill"]
    finally:
        session.close()
    assert any("not stored: it does what" in e.text for e in events if isinstance(e, ev.Notice))
