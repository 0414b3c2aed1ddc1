"""Critic-only is the last resort, never a quiet success: a task whose words gave no checks and whose critic said
success is labelled critic-only, counted apart (by the critic, not by checks) and, by default, its skill is not
stored as verified (`loop.store_critic_only = false`); with the setting on it is.

A real headless run with the real Ollama client against the fake server: the model turns the words into a
proposal without checks, the planner's code puts a cube in the box, and the critic says success.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fake_ollama import FakeOllama, Reply
from inprocess import completed
from rvlab.loop.storing import CRITIC_ONLY_NOT_STORED
from rvlab.runs.metrics import run_metrics

WORDS = "tidy the red one away, you know where"
PROPOSAL = json.dumps({"name": "tidy_red", "description": WORDS, "success_criteria": "", "checks": [],
                       "difficulty": 2, "required_skills": []})
PLAN = '''```python
SKILL_METADATA = {"name": "put_red_in_box", "description": "Put cube_red into the open box.", "tags": ["box"]}

def run(robot, cube_name="cube_red"):
    box = robot.get_observation()["box"]
    size = robot.get_observation()["objects"][cube_name]["size"]
    bx, by, floor_z = box["position"]
    return skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=[bx, by], target_z=floor_z + size[2] / 2)
```'''
CRITIC = json.dumps({"success": True, "reasoning": "the red cube is in the box", "confidence": 0.9})


def _run(tmp_path: Path, store_critic_only: bool) -> tuple[dict, Path, str]:
    tasks = tmp_path / "tasks.json"
    tasks.write_text(json.dumps({"tasks": [{"name": "tidy_red", "description": WORDS}]}))
    home = tmp_path / "home"
    with FakeOllama() as fake:
        fake.queue(Reply(text=PROPOSAL), Reply(text=PLAN), Reply(text=CRITIC))
        fake.default = Reply(text=CRITIC)
        out = completed(["--auto", "--home", str(home), "--json", "--llm", "ollama", "--task-file", str(tasks),
                         "--tasks", "1", "--retries", "1"],
                        {"OLLAMA_HOST": fake.url, "RVLAB_LOOP__STORE_CRITIC_ONLY": str(store_critic_only).lower()})
    assert out.returncode in (0, 3), out.stderr[-3000:]
    (run_dir,) = list((home / "runs").iterdir())
    return json.loads(out.stdout), run_dir, out.stderr


def _learned(home: Path) -> list[str]:
    return [json.loads(p.read_text())["name"] for p in (home / "library" / "skills").glob("*/v*.json")
            if json.loads(p.read_text())["provenance"]["source"] == "learned"]


@pytest.mark.parametrize("store_critic_only", [False, True])
def test_a_critic_only_success_is_labelled_counted_apart_and_not_stored_by_default(tmp_path, store_critic_only):
    summary, run_dir, err = _run(tmp_path, store_critic_only)
    [task] = summary["tasks"]
    assert task["critic_only"] is True and task["checks_origin"] == "none" and task["success"] is True
    assert "(critic-only)" in err  # the headless line says whose word it was
    assert summary["verified_by"] == {"checks": 0, "critic": 1}
    metrics = run_metrics(run_dir).to_dict()
    assert metrics["verified_by"] == {"checks": 0, "critic": 1}
    decision = run_dir / "attempts" / "000-1" / "store_decision.json"
    if store_critic_only:
        assert len(_learned(tmp_path / "home")) == 1 and task["skill"] and not decision.exists()
    else:
        assert _learned(tmp_path / "home") == [] and task["skill"] in (None, "")
        assert json.loads(decision.read_text()) == {"decision": "not_stored", "critic_only": True,
                                                    "reason": CRITIC_ONLY_NOT_STORED}


@pytest.mark.parametrize("critic_only_retries, attempts", [(None, 1), (2, 2)])
def test_a_critic_only_task_gets_one_attempt_unless_told_more(tmp_path, critic_only_retries, attempts):
    """Each further attempt of a task without checks is a planner, a critic and a reflection call, judged by a
    critic that cannot tell success from failure: by default there is one (`loop.critic_only_retries`), at
    most `loop.retries`."""
    tasks = tmp_path / "tasks.json"
    tasks.write_text(json.dumps({"tasks": [{"name": "tidy_red", "description": WORDS}]}))
    failed = json.dumps({"success": False, "reasoning": "nothing moved", "confidence": 0.9})
    env = {} if critic_only_retries is None else {"RVLAB_LOOP__CRITIC_ONLY_RETRIES": str(critic_only_retries)}
    with FakeOllama() as fake:
        fake.queue(Reply(text=PROPOSAL), Reply(text=PLAN), Reply(text=failed))
        fake.default = Reply(text=failed)
        out = completed(["--auto", "--home", str(tmp_path / "home"), "--json", "--llm", "ollama", "--task-file",
                         str(tasks), "--tasks", "1", "--retries", "3"], {"OLLAMA_HOST": fake.url, **env})
    [task] = json.loads(out.stdout)["tasks"]
    assert task["critic_only"] is True and task["success"] is False
    assert task["attempts"] == attempts
