"""`loop.words_agreement = k`: a person's words derived k times by the model (the real Ollama client against the
fake Ollama server), and only a goal that more than half of the derivations mean is used (rvlab.goals.agreement:
each one's predicted end state meets the other's checks, so the same goal said with or without a guard agrees);
with no such majority the task gets no checks, with the problem said. 1, the default, derives once."""

from __future__ import annotations

import json
import os

import pytest
from fake_ollama import FakeOllama, Reply
from inprocess import run_rvlab

from rvlab.goals.agreement import agree
from rvlab.goals.observe import seeded_observation

TEXT = "I want the red one sitting on top of the green one"  # no phrase rule reads it: the model derives it
RED_ON_GREEN = [{"check": "on_top", "a": "cube_red", "b": "cube_green", "tol": 0.01}]
RED_ON_GREEN_KEPT = RED_ON_GREEN + [{"check": "unchanged", "except": ["cube_red"], "tol": 0.01}]
GREEN_ON_RED = [{"check": "on_top", "a": "cube_green", "b": "cube_red", "tol": 0.01}]
RED_IN_BOX = [{"check": "in_box", "obj": "cube_red", "tol": 0.01}]


def _reply(checks) -> Reply:
    return Reply(text=json.dumps({"name": "words_task", "description": TEXT, "success_criteria": TEXT,
                                  "checks": checks, "difficulty": 2, "required_skills": []}))


def _dry_run(tmp_path, k: int, *goals) -> tuple[dict, int]:
    with FakeOllama() as fake:
        fake.queue(*(_reply(g) for g in goals))
        code, out, err = run_rvlab(["solve", TEXT, "--dry-run", "--json", "--llm", "ollama", "--model",
                                    "qwen2.5-coder:1.5b", "--scene", "tabletop", "--home", str(tmp_path / "home")],
                                   {"OLLAMA_HOST": fake.url, "RVLAB_CONFIG": os.devnull,
                                    "RVLAB_LOOP__WORDS_AGREEMENT": str(k)})
        asked = len(fake.chat_requests())
    assert code in (0, 1), err[-2000:]
    return json.loads(out)["tasks"][0], asked


def test_goals_that_mean_each_other_agree_and_others_do_not():
    obs = seeded_observation("tabletop", None)
    assert agree(RED_ON_GREEN, RED_ON_GREEN_KEPT, obs)
    assert not agree(RED_ON_GREEN, GREEN_ON_RED, obs)
    assert not agree(RED_ON_GREEN, RED_IN_BOX, obs)


def test_once_by_default(tmp_path):
    task, asked = _dry_run(tmp_path, 1, GREEN_ON_RED)
    assert asked == 1 and task["checks_origin"] == "llm" and task["checks"][0]["a"] == "cube_green"


def test_a_goal_most_derivations_mean_is_used(tmp_path):
    task, asked = _dry_run(tmp_path, 3, GREEN_ON_RED, RED_ON_GREEN, RED_ON_GREEN_KEPT)
    assert asked == 3 and task["checks_origin"] == "llm"
    assert task["checks"][0] == RED_ON_GREEN[0]  # the first derivation two of the three mean
    assert task["llm_calls"] == 3


@pytest.mark.parametrize("goals", [(RED_ON_GREEN, GREEN_ON_RED, RED_IN_BOX), (RED_ON_GREEN, GREEN_ON_RED)])
def test_no_majority_leaves_the_task_without_checks_and_says_why(tmp_path, goals):
    task, asked = _dry_run(tmp_path, len(goals), *goals)
    assert asked == len(goals) and task["checks_origin"] == "none" and not task["checks"]
    assert any("disagree" in p and "loop.words_agreement" in p for p in task["problems"])


def test_a_bad_setting_is_one_line_naming_it(tmp_path):
    code, out, err = run_rvlab(["solve", TEXT, "--dry-run", "--llm", "scripted", "--home", str(tmp_path)],
                               {"RVLAB_CONFIG": os.devnull, "RVLAB_LOOP__WORDS_AGREEMENT": "9"})
    assert code == 2 and "loop.words_agreement" in err and err.count("\n") == 1
