"""Direct reuse of a learned joint carry (issues 30 and 31): once a skill that carries a fixture's handle by a
travel is verified (here on opening a drawer), a later task that asks another joint state of that kind of
fixture is done by calling it with the travel rvlab computes, with no planner request, and its checks pass in
physics. The real Ollama client against the fake Ollama server, the real library, sandbox and physics."""

from __future__ import annotations

import json
from pathlib import Path

from fake_ollama import FakeOllama, Reply
from loop_support import Collector, loop_settings

from rvlab.approval import AutoApproval
from rvlab.loop import build_session

HANDLE_EXAMPLE = Path(__file__).resolve().parents[1] / "prompts" / "examples" / "handle.py"


# the reply the 1.5B model gave on such a prompt: the example with the parameters line's values as defaults
CARRY = HANDLE_EXAMPLE.read_text().replace('"name": "carry_fixture_handle"', '"name": "carry_handle"') \
    .replace("travel=0.03", "travel=0.1")

OPEN_THE_DRAWER = '''[[tasks]]
name = "drawer_open"
description = "Open the drawer."
checks = [{check = "is_open", obj = "drawer", fraction = 0.8}]
'''


def _run(tmp_path, tasks_toml: str, replies: list[str]) -> tuple[dict, list, list]:
    """The loop over `tasks_toml` on the workshop, direct reuse on, the planner answered by `replies` in turn:
    (summary, events, the planner requests)."""
    tasks = tmp_path / "tasks.toml"
    tasks.write_text(tasks_toml)
    count = tasks_toml.count("[[tasks]]")
    events = Collector()
    with FakeOllama() as fake:
        fake.queue(*(Reply(text=f"```python\n{r}```") for r in replies))
        settings = loop_settings(tmp_path, **{"llm.backend": "ollama", "llm.ollama_host": fake.url,
                                              "sim.scene": "workshop", "loop.task_file": str(tasks),
                                              "loop.reuse": "direct", "loop.tasks": count})
        session = build_session(settings, events, AutoApproval())
        try:
            summary = session.loop.run(count)
        finally:
            session.close()
        assert fake.errors == []
        planner = [r.body for r in fake.chat_requests()]
    return summary, events, planner


def test_a_joint_task_a_learned_carry_covers_runs_it_with_the_computed_travel_and_no_planner_request(tmp_path):
    summary, events, planner = _run(tmp_path, OPEN_THE_DRAWER + '''
[[tasks]]
name = "drawer_half_out"
description = "Pull the drawer out half way."
checks = [{check = "joint_at", obj = "drawer", value = 0.05, tol = 0.01}]
''', [CARRY])
    learned, reused = summary["tasks"]
    assert learned["success"] and len(planner) == 1
    assert "travel=0.1" in json.dumps(planner[0]["messages"])  # the travel the prompt gave the model
    assert reused["success"] and reused["llm_calls"] == 0 and reused["reused"] == learned["skill"]
    code = next(e.code for e in events if getattr(e, "kind", "") == "code_ready" and e.task_id == 1)
    assert 'skills.call("carry_handle"' in code and "0.05" in code


def test_a_cube_shut_in_the_drawer_once_the_carry_is_learned_is_the_carry_the_seed_placement_and_the_carry_back(
        tmp_path):
    """Once a carry is verified, a cube into the shut drawer needs no planner request: rvlab writes the carry out,
    the seed skill's placement into the drawer and the carry back (direct reuse of the learned step beside the
    seed one), and the cube ends inside the shut drawer in physics. That chain, verified and stored, is then one
    call for another cube."""
    summary, events, planner = _run(tmp_path, OPEN_THE_DRAWER + '''
[[tasks]]
name = "red_shut_in"
description = "Put cube_red into the drawer and shut it."
checks = [{check = "in_container", obj = "cube_red", container = "drawer", state = "closed"},
          {check = "unchanged", except = ["cube_red"]}]

[[tasks]]
name = "green_shut_in"
description = "Put cube_green into the drawer and shut it."
checks = [{check = "in_container", obj = "cube_green", container = "drawer", state = "closed"},
          {check = "unchanged", except = ["cube_green"]}]
''', [CARRY])
    opened, red, green = summary["tasks"]
    assert opened["success"] and len(planner) == 1
    for task in (red, green):
        assert task["success"] and task["llm_calls"] == 0 and task["checks_passed"], task
    assert red["reused"] == "carry_handle@1, pick_and_place_cube@1"
    assert red["skill"].split("@")[0].endswith("_with_carry_handle")  # named for the learned skill it composes
    assert green["reused"] == red["skill"]  # the chain verified on the red cube, stored, is one call for the green
    code = next(e.code for e in events if getattr(e, "kind", "") == "code_ready" and e.task_id == 1)
    calls = [line.strip() for line in code.splitlines() if "skills.call(" in line]
    assert [c.split('"')[1] for c in calls] == ["carry_handle", "pick_and_place_cube", "carry_handle"], code
