"""`rvlab solve` starts at once when a verified learned skill covers the task (issue 30, item 4): a direct-reuse
attempt runs before the library is searched and never waits for the embedding model; a direct attempt that
fails is followed by the search (the model loads then) and a planned attempt; where a search could change the
direct attempt (two learned skills cover the same sub-goal) the search still comes first.

Real library files, real physics and sandbox, the real Ollama client against the fake server; the embedding
model is the real one behind a counting embedder, so "never loaded" is the model's own state, not a guess.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import hypothesis
import pytest
from hypothesis import strategies as st
from fake_ollama import FakeOllama, Reply
from inprocess import run_rvlab
from loop_support import loop_settings

from rvlab.agents.decompose import decompose
from rvlab.agents.prompts import parse_skills_text
from rvlab.goals.generate import draw_goal
from rvlab.library import embeddings, indexing
from rvlab.library.embeddings import Embedder
from rvlab.library.store import SkillLibrary, default_seed_dir
from rvlab.loop.attempts import same_in_any_order, searches_first

IN_BOX = '''SKILL_METADATA = {{
    'name': '{name}',
    'description': 'Pick up a cube and set it down inside the open box.',
    'tags': ['box', 'place', 'cube'],
}}

def run(robot, cube_name="{cube}"):
{guard}    box = robot.get_observation()["box"]
    size = robot.get_observation()["objects"][cube_name]["size"]
    bx, by, floor_z = box["position"]
    return bool(skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=[bx, by],
                            target_z=floor_z + size[2] / 2))
'''
ONLY_RED = '    if cube_name != "cube_red":\n        return False\n'  # verified on cube_red, wrong for any other


def in_box_skill(name: str = "put_cube_in_box", cube: str = "cube_red", guard: str = "") -> str:
    return IN_BOX.format(name=name, cube=cube, guard=guard)


def learned_library(root: Path, *skills: tuple[str, str]) -> Path:
    """The seed skills plus learned ones, each (source, the object its in-box task moved) stored as the loop stores
    a skill its task's checks verified (provenance with the learned task and its passed checks)."""
    library = SkillLibrary(root, seed_dir=default_seed_dir())
    for source, cube in skills:
        checks = [{"check": "in_box", "obj": cube, "tol": 0.01},
                  {"check": "unchanged", "except": [cube], "tol": 0.01}]
        task = {"name": f"put_{cube}_in_box", "description": f"Put {cube} into the box.", "checks": checks,
                "difficulty": 2, "required_skills": []}
        library.add(source, {"source": "learned", "task": task["name"], "verdict": "success",
                             "checks": [{"name": c["check"], "passed": True, "check": c} for c in checks],
                             "scene": "tabletop", "extra": {"learned_task": task}}, index=False)
    return root


def learned_record(name: str, params: dict, checks: list[dict]) -> SimpleNamespace:
    """A library record as the loop stores one, learned on a one-object task with `checks` (no files: the
    decomposition reads only these fields)."""
    provenance = SimpleNamespace(source="learned", verdict="success", checks=[{"passed": True}],
                                 extra={"learned_task": {"name": f"{name}_task", "checks": checks}})
    return SimpleNamespace(name=name, version=1, ref=f"{name}@1", params=params, provenance=provenance,
                           status="verified", description="", tags=[], accepts_any_kwargs=False)


class CountingEmbedder(Embedder):
    """The real model (already loaded by the session's `embedder` fixture), handed over on `load`, counted."""

    def __init__(self, real: Embedder) -> None:
        super().__init__()
        self.real, self.loads = real, 0

    def load(self) -> "CountingEmbedder":
        with self._load_lock:
            if self._model is None:
                self.loads += 1
                self._model = self.real._model
        return self


@pytest.fixture
def model(monkeypatch, embedder) -> CountingEmbedder:
    """The process-wide embedder replaced by a counting one that has not loaded."""
    counting = CountingEmbedder(embedder)
    monkeypatch.setattr(embeddings, "_shared", counting)
    return counting


@pytest.fixture
def index_opens(monkeypatch) -> list[Path]:
    """Every library index this process opens (its path)."""
    opened: list[Path] = []
    real = indexing.acquire_index

    def acquire(config: Any, library_dir: Path) -> Any:
        opened.append(Path(library_dir))
        return real(config, library_dir)

    monkeypatch.setattr(indexing, "acquire_index", acquire)
    return opened


def solve(tmp_path: Path, library: Path, text: str, fake: FakeOllama) -> tuple[int, dict, list[dict]]:
    """`rvlab solve TEXT --no-store --json` in this process against the fake server: (exit code, the JSON
    summary, the run's events)."""
    code, out, err = run_rvlab(["solve", text, "--no-store", "--json", "--home", str(tmp_path / "home"),
                                "--library", str(library), "--llm", "ollama"],
                               env={"RVLAB_CONFIG": os.devnull, "RVLAB_LLM__OLLAMA_HOST": fake.url})
    summary = json.loads(out.strip().splitlines()[-1])
    events = [json.loads(line) for line in
              (Path(summary["run_dir"]) / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    assert fake.errors == [], err
    return code, summary, events


def order(events: list[dict]) -> list[str]:
    """The events that say where the search came: states entered, sub-goals, code and verdicts."""
    out = []
    for e in events:
        if e["kind"] == "state_changed" and e["state"] in ("retrieving", "generating"):
            out.append(f"{e['state']}")
        elif e["kind"] in ("decomposition_ready", "code_ready", "verdict_ready"):
            out.append(f"{e['kind']} {e['attempt']}")
    return [k for i, k in enumerate(out) if i == 0 or out[i - 1] != k]


def test_a_direct_reuse_solve_never_loads_the_model_nor_opens_the_index(tmp_path, model, index_opens):
    library = learned_library(tmp_path / "lib", (in_box_skill(), "cube_red"))
    with FakeOllama() as fake:
        code, summary, events = solve(tmp_path, library, "put cube_green in the box", fake)
        assert fake.chat_requests() == []
    [task] = summary["tasks"]
    assert code == 0 and task["success"] and task["checks_passed"]
    assert (task["reused"], task["reuse_verified"], task["llm_calls"]) == ("put_cube_in_box@1", True, 0)
    assert model.loads == 0 and not model.loaded  # no search: the model was never asked for
    assert index_opens == []  # nor the vector index (with --no-store nothing is written to it)
    assert "retrieving" not in order(events)


def test_a_failed_direct_attempt_searches_then_plans_with_the_search_s_skills(tmp_path, model, index_opens):
    library = learned_library(tmp_path / "lib", (in_box_skill(guard=ONLY_RED), "cube_red"))
    with FakeOllama() as fake:
        fake.queue(Reply(text="```python\n" + in_box_skill("box_any_cube", "cube_green") + "```"))
        code, summary, events = solve(tmp_path, library, "put cube_green in the box", fake)
        [planner] = [r.body for r in fake.chat_requests()]
    [task] = summary["tasks"]
    assert code == 0 and task["success"] and task["attempts"] == 2
    assert (task["reused"], task["reuse_verified"], task["llm_calls"]) == ("put_cube_in_box@1", False, 1)
    # the search came after the direct attempt's verdict, before the planner; the sub-goals were said once
    assert order(events) == ["decomposition_ready 0", "generating", "code_ready 1", "verdict_ready 1",
                             "retrieving", "generating", "code_ready 2", "verdict_ready 2"]
    assert model.loads == 1 and index_opens == [library]  # the planned attempt's search needed both
    prompt = planner["messages"][-1]["content"]
    with SkillLibrary(library) as reader:
        hits = reader.search("put cube_green in the box", k=loop_settings(tmp_path).loop.top_k)
    assert {h.name for h in hits} <= {name for name, _ in parse_skills_text(prompt)}  # the search's skills shown
    assert "Attempt 1 failed" in prompt


def test_two_learned_skills_covering_a_sub_goal_leave_the_choice_to_the_search(tmp_path, model, index_opens):
    # either covers cube_green's move into the box: which the call names is the search's order, so it comes first
    library = learned_library(tmp_path / "lib", (in_box_skill(), "cube_red"),
                              (in_box_skill("drop_block_into_box", "cube_blue"), "cube_blue"))
    with FakeOllama() as fake:
        code, summary, events = solve(tmp_path, library, "put cube_green in the box", fake)
        assert fake.chat_requests() == []
    [task] = summary["tasks"]
    assert code == 0 and task["success"] and task["llm_calls"] == 0 and task["reused"]
    assert order(events)[:3] == ["retrieving", "decomposition_ready 0", "generating"]
    assert model.loads == 1 and index_opens == [library]


def test_the_model_loads_from_the_start_only_when_the_first_task_will_search(tmp_path):
    seeds = SkillLibrary(tmp_path / "seeds", seed_dir=default_seed_dir()).list()
    learned = SkillLibrary(learned_library(tmp_path / "learned", (in_box_skill(), "cube_red"))).list()
    assert not searches_first("direct", True, learned)  # a given task direct reuse may do
    assert searches_first("direct", True, seeds)  # nothing direct reuse may call: the planner's search comes
    assert searches_first("plan", True, learned)  # every attempt planned, after a search
    assert searches_first("direct", False, learned)  # the curriculum: novelty by meaning, required skills


def test_a_direct_reuse_solve_imports_neither_torch_nor_qdrant_nor_the_lab(tmp_path):
    library = learned_library(tmp_path / "lib", (in_box_skill(), "cube_red"))
    seen = tmp_path / "modules.json"
    script = ("import json, sys\nfrom rvlab.cli import main\n"
              "code = main(sys.argv[2:])\n"
              "watched = ('torch', 'sentence_transformers', 'qdrant_client', 'textual', 'rich')\n"
              "open(sys.argv[1], 'w').write(json.dumps({'code': code, 'imported': [m for m in watched "
              "if m in sys.modules]}))\n")
    run = subprocess.run([sys.executable, "-c", script, str(seen), "solve", "put cube_green in the box",
                          "--no-store", "--json", "--home", str(tmp_path / "home"), "--library", str(library),
                          "--llm", "scripted"], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "RVLAB_CONFIG": os.devnull})
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout.strip().splitlines()[-1])["tasks"][0]["reused"] == "put_cube_in_box@1"
    assert json.loads(seen.read_text()) == {"code": 0, "imported": []}


@pytest.mark.parametrize("required, searched", [("pick_and_place_cube", False), ("drop_into_container", True)])
def test_a_required_skill_found_by_name_needs_no_search_one_found_by_meaning_does(tmp_path, model, index_opens,
                                                                                   required, searched):
    library = learned_library(tmp_path / "lib", (in_box_skill(), "cube_red"))
    tasks = tmp_path / "tasks.toml"
    tasks.write_text(f'[[tasks]]\nname = "green_in_box"\ndescription = "Put cube_green into the box."\n'
                     f'checks = [{{check = "in_box", obj = "cube_green"}}]\nrequired_skills = ["{required}"]\n')
    with FakeOllama() as fake:
        code, out, err = run_rvlab(["--auto", "--task-file", str(tasks), "--no-store", "--json", "--home",
                                    str(tmp_path / "home"), "--library", str(library), "--llm", "ollama"],
                                   env={"RVLAB_CONFIG": os.devnull, "RVLAB_LLM__OLLAMA_HOST": fake.url})
        assert fake.chat_requests() == [] and fake.errors == []
    [task] = json.loads(out.strip().splitlines()[-1])["tasks"]
    assert code == 0 and (task["reused"], task["llm_calls"]) == ("put_cube_in_box@1", 0), err
    assert (model.loads, index_opens) == ((1, [library]) if searched else (0, []))


# ---- the rule it rests on, over generated goals: the reversed order agrees only when every order does ----------

PLACE = learned_record("set_cube_down", {"cube_name": "cube_red", "target_xy": [0.5, 0.1]},
                       [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1]}])
PLACE_TOO = learned_record("place_block", {"block": "cube_blue", "spot": [0.4, -0.1]},
                           [{"check": "near_xy", "obj": "cube_blue", "xy": [0.4, -0.1]}])
STACK = learned_record("put_cube_on", {"top": "cube_red", "bottom": "cube_blue"},
                       [{"check": "on_top", "a": "cube_red", "b": "cube_blue"}])
POOL = [PLACE, PLACE_TOO, STACK]


@hypothesis.settings(max_examples=40, deadline=None)
@hypothesis.given(st.integers(min_value=0, max_value=2**31), st.lists(st.booleans(), min_size=3, max_size=3))
def test_sub_goals_the_reversed_order_agrees_on_are_those_of_every_search_order(seed, keep):
    rng = random.Random(seed)
    goal = draw_goal(rng)
    skills = [s for s, k in zip(POOL, keep) if k]
    forward = decompose(goal.checks, goal.observation, skills)
    if not same_in_any_order(goal.checks, goal.observation, skills, forward):
        return  # some sub-goal has two covering skills: the search's order decides, and the loop searches first
    for _ in range(4):  # the search's hits first (any of them, any order), then the library's order
        shown = rng.sample(skills, rng.randint(0, len(skills)))
        assert decompose(goal.checks, goal.observation, shown + skills).to_dict() == forward.to_dict()


def test_two_skills_covering_one_sub_goal_are_not_the_same_in_any_order():
    goal = next(g for g in (draw_goal(random.Random(s)) for s in range(200))
                if any(c["check"] == "near_xy" for c in g.checks))
    forward = decompose(goal.checks, goal.observation, [PLACE, PLACE_TOO])
    assert forward.subgoals and {s.covered_by for s in forward.subgoals} & {"set_cube_down", "place_block"}
    assert not same_in_any_order(goal.checks, goal.observation, [PLACE, PLACE_TOO], forward)
    assert same_in_any_order(goal.checks, goal.observation, [PLACE], decompose(goal.checks, goal.observation, [PLACE]))
