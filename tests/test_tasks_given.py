"""A given task becomes a proposal for its scene: checks as given, from the phrase rules, from the LLM (the real
Ollama client against the fake Ollama server), or none (critic-only)."""

from __future__ import annotations

import json

from fake_ollama import FakeOllama, Reply
from test_agents_support import scene

from rvlab.agents.llm.ollama_backend import OllamaBackend
from rvlab.config import Settings
from rvlab.tasks.given import describe_checks, prepare
from rvlab.tasks.taskfile import TaskSpec

OBS = scene()


def test_given_checks_are_validated_against_the_scene():
    ok = prepare(TaskSpec("yellow_up", "Stack cube_yellow on cube_blue.",
                          checks=[{"check": "on_top", "a": "cube_yellow", "b": "cube_blue"}]), OBS)
    assert ok.checks_origin == "given" and ok.proposal is not None and ok.proposal.checks_origin == "given"
    assert ok.proposal.checks[0]["tol"] == 0.01 and ok.proposal.source == "user" and not ok.critic_only
    bad = prepare(TaskSpec("far_away", "x", checks=[{"check": "near_xy", "obj": "cube_red", "xy": [0.9, 0.0]}]), OBS)
    assert bad.proposal is None and "outside the workspace" in bad.problems[0]
    unknown = prepare(TaskSpec("ghost", "x", checks=[{"check": "in_box", "obj": "cube_pink"}]), OBS)
    assert unknown.proposal is None and "cube_pink" in unknown.problems[0]


def test_given_duplicate_checks_run_once():
    same = {"check": "on_top", "a": "cube_yellow", "b": "cube_blue"}
    given = prepare(TaskSpec("yellow_up", "Stack cube_yellow on cube_blue.", checks=[same] * 3000), OBS)
    assert given.proposal is not None and len(given.proposal.checks) == 1


def test_a_task_file_with_too_many_checks_is_one_short_error(tmp_path):
    import pytest

    from rvlab.goals.vocabulary import MAX_CHECKS
    from rvlab.tasks.given import load_runnable
    from rvlab.tasks.taskfile import TaskFileError

    checks = ", ".join(f'{{check = "near_xy", obj = "cube_red", xy = [{0.3 + i / 100_000:.5f}, 0.0]}}'
                       for i in range(20_000))
    path = tmp_path / "many.toml"
    path.write_text(f'[[tasks]]\nname = "many_checks"\ndescription = "x"\nchecks = [{checks}]\n')
    with pytest.raises(TaskFileError, match=rf"many_checks\)\.checks: more than {MAX_CHECKS}") as info:
        load_runnable(path, "tabletop")
    assert len(str(info.value)) < 300


def test_phrase_rules_cover_common_phrasings_without_an_llm():
    given = prepare(TaskSpec("blue_in_box", "Put the blue cube in the box"), OBS)
    assert given.checks_origin == "phrase_rules" and given.calls == []
    assert describe_checks(given.proposal.checks) == "in_box(obj=cube_blue); unchanged(except=[cube_blue])"


def test_a_list_of_objects_is_not_narrowed_to_the_first_by_a_rule():
    given = prepare(TaskSpec("two_in_box", "Put cube_green and cube_blue in the box"), OBS)
    assert given.checks_origin == "phrase_rules" and not given.critic_only
    assert [c.get("obj") for c in given.proposal.checks if c["check"] == "in_box"] == ["cube_green", "cube_blue"]
    given = prepare(TaskSpec("two_on_one", "Put cube_green and cube_blue on cube_red"), OBS)
    assert given.checks_origin == "none" and given.critic_only  # no rule holds it, no LLM given: said so


def test_free_text_goes_to_the_llm_and_its_checks_are_validated():
    reply = {"checks": [{"check": "stack", "objs": ["cube_red", "cube_green", "cube_blue", "cube_yellow"]}]}
    settings = Settings()
    with FakeOllama() as fake:
        settings.llm.ollama_host = fake.url
        fake.queue(Reply(text="not json at all"), Reply(text=json.dumps(reply)))
        given = prepare(TaskSpec("make_a_tower", "build a tower of three cubes"), OBS, llm=OllamaBackend(settings.llm),
                        settings=settings)
        assert fake.errors == []
    assert given.checks_origin == "llm" and len(given.calls) == 2  # re-asked once with the problem named
    assert given.proposal.name == "make_a_tower" and given.proposal.description == "build a tower of three cubes"
    assert given.proposal.checks[0]["check"] == "stack" and given.proposal.difficulty == 5  # 1 + objects moved
    assert "build a tower of three cubes" in given.calls[0].prompt and "Request from a person" in given.calls[0].prompt


def test_no_usable_llm_answer_leaves_a_critic_only_task_with_the_reason():
    settings = Settings()
    with FakeOllama() as fake:
        settings.llm.ollama_host = fake.url
        fake.queue(*[Reply(text='{"name": "x"}')] * 3)
        given = prepare(TaskSpec("make_a_tower", "build a tower of three cubes"), OBS, llm=OllamaBackend(settings.llm),
                        settings=settings)
    assert given.checks_origin == "none" and given.critic_only and given.problems and len(given.calls) == 3


def test_a_runnable_task_file_has_only_checks_its_scene_can_evaluate(tmp_path):
    import pytest

    from rvlab.tasks.given import load_runnable
    from rvlab.tasks.taskfile import TaskFileError

    path = tmp_path / "tasks.toml"
    task = '[[tasks]]\nname = "{name}"\ndescription = "x"\nscene = "{scene}"\nchecks = [{{check = "in_box", obj = "{obj}"}}]\n'
    path.write_text(task.format(name="green_in", scene="tabletop", obj="green_cube")
                    + task.format(name="purple_in", scene="six_cubes", obj="cube_purple"))
    assert [t.name for t in load_runnable(path, "tabletop").tasks] == ["green_in", "purple_in"]
    path.write_text(task.format(name="purple_in", scene="tabletop", obj="cube_purple"))
    with pytest.raises(TaskFileError, match=r"tasks\[0\] \(purple_in\)\.checks\[0\]: .*'cube_purple'"):
        load_runnable(path, "six_cubes")  # checked against the task's own scene
