"""The store-time names and descriptions, and the planner's example choice, over generated goals stay what they
were recorded as (tests/fixtures/goal_words.json).

Why recorded: those words and that choice reach the planner's prompt and the library, and every replay test
compares prompts byte for byte. When the facts behind them (which verb, which phrase, which example fits a
predicate) moved from tables in `agents.naming` and `agents.planner` onto the predicate classes, nothing of
what they produce was to change. The fixture was written by this file's `record()` from the code before that
move (`python tests/test_goal_words_recorded.py --record`, never by hand) over goals drawn by
`rvlab.goals.generate` (placement goals on the three scenes, workshop goals with fixtures), each goal whole and
each of its checks alone and in pairs, plus every registered predicate on its own. Inputs are stored with the
outputs, so a later change to the generator does not move the fixture.
"""

from __future__ import annotations

import itertools
import json
import random
import sys
from pathlib import Path
from typing import Any

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "goal_words.json"
PARAMS = ("cube_names", "targets")


def words_of(checks: list[dict[str, Any]], shapes: dict[str, str]) -> dict[str, Any]:
    """What the code makes of one goal's checks: the derived name, the description (without and with run()
    keywords) and the planner's matched example (no sub-goals, no keywords: the check-driven part)."""
    from rvlab.goals import vocabulary as ck
    from rvlab.agents import naming
    from rvlab.agents.planner import choose_example
    from rvlab.agents.proposal import TaskProposal

    kinds = [str(c.get("check")) for c in checks]
    moved = ck.moved_objects(checks)
    task = TaskProposal(name="t", description="", success_criteria="", checks=list(checks), difficulty=1)
    return {"name": naming.derived_name(kinds, moved, shapes),
            "description": naming.derived_description(kinds, ()),
            "description_params": naming.derived_description(kinds, PARAMS),
            "example": choose_example(task)}


def _inputs() -> list[dict[str, Any]]:
    """The goals the fixture records: generated ones, their checks alone and in pairs, every predicate alone."""
    from rvlab.goals.generate import draw_fixture_goal, draw_goal
    from rvlab.goals.predicates import REGISTRY

    goals: list[tuple[list[dict[str, Any]], dict[str, Any]]] = []
    rng = random.Random(28)
    for _ in range(80):
        d = draw_goal(rng)
        goals.append((d.checks, d.observation))
    rng = random.Random(280)
    for _ in range(20):
        d = draw_fixture_goal(rng)
        goals.append((d.checks, d.observation))
    seen: set[str] = set()
    out: list[dict[str, Any]] = []

    def add(checks: list[dict[str, Any]], obs: dict[str, Any]) -> None:
        named = json.dumps(checks)  # only the shapes of objects a check names can reach a name
        shapes = {n: str(o.get("shape", "box")) for n, o in (obs.get("objects") or {}).items() if f'"{n}"' in named}
        key = json.dumps([checks, shapes], sort_keys=True)
        if key not in seen:
            seen.add(key)
            out.append({"checks": checks, "shapes": shapes})

    for checks, obs in goals:
        add(list(checks), obs)
        for c in checks:
            add([c], obs)
        for pair in itertools.combinations(checks, 2):
            add(list(pair), obs)
    singles: dict[str, tuple[dict[str, Any], list[dict[str, Any]], dict[str, Any]]] = {}
    for checks, obs in goals:
        for c in checks:
            singles.setdefault(str(c["check"]), (c, checks, obs))
    if "turned_by" not in singles and "yaw_is" in singles:  # the generator draws a yaw, never a turn
        yaw, checks, obs = singles["yaw_is"]
        turn = {"check": "turned_by", "obj": yaw["obj"], "angle": 0.5}
        singles["turned_by"] = (turn, checks, obs)
        add([turn], obs)
        for c in checks:
            add([turn, c], obs)
    assert set(singles) == set(REGISTRY), sorted(set(REGISTRY) - set(singles))  # every predicate is recorded
    return out


def record() -> None:
    entries = [{**e, **words_of(e["checks"], e["shapes"])} for e in _inputs()]
    lines = ",\n".join(json.dumps(e, sort_keys=True, separators=(",", ":")) for e in entries)
    FIXTURE.write_text("[\n" + lines + "\n]\n", encoding="utf-8")
    print(f"{len(entries)} goals recorded in {FIXTURE}")


def _entries() -> list[dict[str, Any]]:
    return json.loads(FIXTURE.read_text(encoding="utf-8"))


def test_names_descriptions_and_examples_are_as_recorded():
    entries = _entries()
    changed = [(e["checks"], {k: e[k] for k in ("name", "description", "description_params", "example")},
                words_of(e["checks"], e["shapes"])) for e in entries]
    changed = [c for c in changed if c[1] != c[2]]
    assert not changed, f"{len(changed)} of {len(entries)} differ; first: {changed[0]}"


def test_the_recording_covers_every_predicate_name_and_example():
    """The fixture is not a trivial one: every predicate appears, and the recorded goals reach every verb of
    the derived names and every example the checks can choose."""
    from rvlab.goals.predicates import REGISTRY

    from rvlab.goals.generate_start_places import KINDS as START_PLACES

    entries = _entries()
    # the start-place predicates came after the recording, and its inputs are the generator's of then
    assert {c["check"] for e in entries for c in e["checks"]} == set(REGISTRY) - set(START_PLACES)
    verbs = {e["name"].split("_")[0] for e in entries}
    assert {"stack", "put", "arrange", "place", "lift", "move"} <= verbs
    assert {e["example"] for e in entries} == {"place", "box", "stack", "line", "lift", "handle"}


if __name__ == "__main__" and "--record" in sys.argv:
    record()
