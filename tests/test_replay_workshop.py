"""Regression: the real qwen2.5-coder:1.5b on the workshop scene (issue 31), recorded and replayed.

- `workshop-ladder`: the ladder's second part (drawer and lid opened and closed, a block pushed, a cube turned,
  then cubes shut in the drawer and the chest and a cube set against the pushed block), from the seed skills,
  storing what verifies; the replay stores the same skills under the same names. Recorded in one go.

- `workshop-learned` / `workshop-seed`: the held-out workshop suite (scenes/suites/workshop.toml, 16 tasks,
  `--no-store`), once from the library the ladder replay stores, once from the seed skills only, each task in a
  world built for it (rvlab.loop.proposing.enter_scene); each replays to the same outcomes, direct reuse
  included (the skill it reused named), with the same tokens, and adds no skill to its library.

Only the model's answers are replayed; prompts, validation, the joint/push/turn moves, direct reuse, sandboxed
physics and checks all run for real, so a change to any of them that changes a prompt makes the replay diverge
(a message names the request): re-record then (the commands are in the expected files).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from inprocess import run_rvlab

pytestmark = pytest.mark.long

FIXTURES = Path(__file__).parent / "fixtures" / "replay"
SUITE = Path(__file__).resolve().parents[1] / "scenes" / "suites" / "workshop.toml"


def _expected(stem: str) -> dict:
    return json.loads((FIXTURES / f"{stem}.expected.json").read_text(encoding="utf-8"))


def _replay(stem: str, home: Path, *args: str) -> dict:
    """The recording replayed, for as many tasks as it has outcomes."""
    expected = _expected(stem)
    code, out, err = run_rvlab(["--auto", "--llm", "replay", "--replay", str(FIXTURES / f"{stem}.jsonl"), "--model",
                                "qwen2.5-coder:1.5b", "--tasks", str(len(expected["outcomes"])), "--json", "--home",
                                str(home), *expected.get("args", []), *args], expected["env"])
    assert code in (0, 1, 3), err[-3000:]  # 3: none verified
    summary = json.loads(out)
    assert summary["backend"] == "replay"
    return summary


def outcomes(summary: dict) -> list[list]:
    return [[t["name"], t["success"], t["attempts"], t["checks_passed"], t.get("reused") or ""]
            for t in summary["tasks"]]


@pytest.fixture(scope="module")
def ladder(tmp_path_factory) -> tuple[dict, Path]:
    home = tmp_path_factory.mktemp("workshop-ladder") / "home"
    return _replay("workshop-ladder", home), home


def test_the_workshop_ladder_replays_to_the_same_outcomes_and_stores_the_same_skills(ladder):
    summary, home = ladder
    expected = _expected("workshop-ladder")
    assert outcomes(summary) == expected["outcomes"]
    assert sorted(p.name for p in (home / "library" / "skills").iterdir()) == expected["library"]
    assert summary["tokens_total"] == expected["tokens_total"]
    assert summary["composition"]["composed"] == expected["composition"]["composed"]


@pytest.mark.timeout(900)
@pytest.mark.parametrize("condition", ["learned", "seed"])
def test_the_held_out_workshop_suite_replays_to_the_same_outcomes_from_each_library(condition, ladder, tmp_path):
    stem = f"workshop-{condition}"
    expected = _expected(stem)
    home = tmp_path / "home"
    if condition == "learned":
        from rvlab.runs.evaluate import copy_library

        copy_library(ladder[1] / "library", home / "library")
    before = _skills(home / "library")
    summary = _replay(stem, home, "--task-file", str(SUITE))
    assert outcomes(summary) == expected["outcomes"]
    assert all(t["llm_calls"] == 0 for t in summary["tasks"] if t.get("reused") and t["attempts"] == 1)
    assert summary["tokens_total"] == expected["tokens_total"]
    from rvlab.sandbox.sources import seed_skills_dir

    seeds = {p.stem for p in seed_skills_dir().glob("*.py")}
    assert _skills(home / "library") - before <= seeds  # --no-store: nothing learned was added


def _skills(library: Path) -> set[str]:
    return {p.name for p in (library / "skills").iterdir()} if (library / "skills").is_dir() else set()


def test_the_chains_the_ladder_stored_hold_where_the_fixtures_stand_elsewhere(ladder, tmp_path):
    """`skills verify --seeds` on the stored chains (open the drawer or the lid, put the cube in, close it): on
    seeded layouts the drawer and the chest stand elsewhere, so the spot inside them the chain has as its
    default is the ladder layout's; the re-targeted call is the one the loop would make (the solver's spot, as
    `learned_moves.placed` maps it), and every layout passes by the task's checks."""
    from rvlab.runs.evaluate import copy_library

    home = tmp_path / "home"
    copy_library(ladder[1] / "library", home / "library")
    for chain in ("move_cube_with_open_drawer", "move_cube_with_open_lid"):
        code, out, err = run_rvlab(["skills", "verify", chain, "--seeds", "2", "--json", "--home", str(home)])
        assert code == 0, err[-2000:]
        (result,) = json.loads(out)["results"]
        assert [r["status"] for r in result["layouts"]] == ["passed"] * 3
        learned, *seeded = result["layouts"]
        spot = next(k for k in learned["kwargs"] if k.endswith("target_xy"))
        assert all(r["retargeted"] and r["kwargs"][spot] != learned["kwargs"][spot] for r in seeded)
