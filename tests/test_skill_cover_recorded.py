"""Which learned skill covers a sub-goal (rvlab.agents.skill_cover.cover) is the same decision over generated
goals as the one recorded: the sub-goals of drawn goals (rvlab.goals.generate, every scene) offered to a pool of
skills each learned on a one-object task of another kind, and the call each skill was given (or none).

Why recorded: the cover used to read which predicates judge a move from a table of names of its own; it now
reads what each learned check declares (its constraints' one move, rvlab.goals.constraints.OneMove). The
recording was made by the table's cover before that change, so this test shows every decision stayed. When a
change to the cover is meant to change decisions, record again (`python tests/test_skill_cover_recorded.py
--record`) and say why in the commit; never edit the file by hand. Recorded again once since: a skill learned
resting across two supports (`stack_on_two`) no longer covers a stack onto one support (its call kept the
learned supports), its 109 decisions the only ones that changed.
"""

from __future__ import annotations

import json
import random
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from rvlab.agents.decompose import decompose
from rvlab.agents.skill_cover import cover
from rvlab.goals.generate import draw_fixture_goal, draw_goal

RECORDING = Path(__file__).parent / "fixtures" / "cover_decisions.json"
GOALS, FIXTURE_GOALS = 160, 20


def learned(name: str, params: dict[str, Any], checks: list[dict[str, Any]]) -> SimpleNamespace:
    """A library record learned on a task with `checks` (the loop keeps the task in its provenance)."""
    return SimpleNamespace(name=name, params=params, description="", tags=[], accepts_any_kwargs=False,
                           provenance=SimpleNamespace(source="learned", extra={"learned_task": {"checks": checks}}))


R, G, B = "cube_red", "cube_green", "cube_blue"
XY, XYZ = [0.5, 0.11], [0.5, 0.11, 0.025]
KEEP = {"check": "unchanged", "except": [R]}
POOL = [
    learned("place_xy", {"cube_name": R, "target_xy": XY},
            [{"check": "near_xy", "obj": R, "xy": XY}, {"check": "on_table", "obj": R}]),
    learned("place_xyz", {"cube_name": R, "target": XYZ}, [{"check": "at", "obj": R, "xyz": XYZ}, KEEP]),
    learned("place_both", {"cube_name": R, "target": XYZ},
            [{"check": "at", "obj": R, "xyz": XYZ}, {"check": "near_xy", "obj": R, "xy": XY}]),
    learned("place_stale", {"cube_name": R, "target_xy": [0.3, 0.3]}, [{"check": "near_xy", "obj": R, "xy": XY}]),
    learned("place_untargeted", {"cube_name": R}, [{"check": "near_xy", "obj": R, "xy": XY}]),
    learned("place_via", {"cube_name": R, "target_xy": XY, "via": [0.3, 0.2]},
            [{"check": "near_xy", "obj": R, "xy": XY}]),
    learned("stack_on", {"top": R, "bottom": G}, [{"check": "on_top", "a": R, "b": G}, KEEP]),
    learned("stack_at_spot", {"top": R, "bottom": G, "bottom_xy": [0.4, 0.0]}, [{"check": "on_top", "a": R, "b": G}]),
    learned("stack_on_two", {"top": R, "bottoms": [G, B]}, [{"check": "on_top", "a": R, "b": [G, B]}]),
    learned("into_box", {"cube_name": R}, [{"check": "in_box", "obj": R}]),
    learned("into_box_kept", {"cube_name": R}, [{"check": "in_box", "obj": R}, KEEP]),
    learned("into_box_at", {"cube_name": R, "spot": XY}, [{"check": "in_box", "obj": R}]),
    learned("place_on", {"cube_name": R, "target_xy": XY, "base": G},
            [{"check": "near_xy", "obj": R, "xy": XY}, {"check": "on_top", "a": R, "b": G}]),
    learned("lift", {"cube_name": R, "dz": 0.1}, [{"check": "lifted", "obj": R, "dz": 0.1}]),
    learned("hold_at", {"cube_name": R, "z": 0.2}, [{"check": "height_of", "obj": R, "z": 0.2}]),
    learned("shift_left", {"cube_name": R}, [{"check": "offset", "obj": R, "d": 0.1, "direction": "left"}]),
    learned("beside", {"cube_name": R, "ref": G}, [{"check": "beside", "obj": R, "ref": G, "side": "left"}]),
    learned("tower", {"cubes": [R, G]}, [{"check": "stack", "objs": [R, G]}]),
    learned("row", {"cube_names": [R, G], "targets": [XY, [0.58, 0.11]]},
            [{"check": "near_xy", "obj": R, "xy": XY}, {"check": "near_xy", "obj": G, "xy": [0.58, 0.11]}]),
    learned("guarded_only", {"cube_name": R}, [{"check": "on_table", "obj": R}]),
    learned("into_drawer", {"cube_name": R}, [{"check": "in_container", "obj": R, "container": "drawer"}]),
    SimpleNamespace(name="unlearned", params={"cube_name": R, "target_xy": XY}, description="", tags=[],
                    accepts_any_kwargs=False, provenance=SimpleNamespace(source="seed", extra={})),
]


def steps() -> list[list[Any]]:
    """The sub-goals of the drawn goals as cover is handed them: [action, object, target, support, alone in the
    box], each distinct one once."""
    rng = random.Random(28)
    goals = [draw_goal(rng) for _ in range(GOALS)] + [draw_fixture_goal(rng) for _ in range(FIXTURE_GOALS)]
    out: list[list[Any]] = []
    for goal in goals:
        subgoals = decompose(goal.checks, goal.observation).subgoals
        alone = sum(1 for s in subgoals if s.action == "in_box") == 1
        for s in subgoals:
            step = [s.action, s.obj, list(s.target), s.support, alone]
            if step not in out:
                out.append(step)
    return out


def decisions(recorded_steps: list[list[Any]]) -> list[dict[str, str]]:
    """Per step, each skill of the pool that covers it with the call it gets (a skill that does not is absent)."""
    out = []
    for act, obj, target, support, alone in recorded_steps:
        calls = {s.name: cover(act, obj, target, support, s, alone) for s in POOL}
        out.append({k: v for k, v in calls.items() if v is not None})
    return out


def test_every_recorded_covering_decision_is_unchanged():
    recording = json.loads(RECORDING.read_text())
    assert {a for a, *_ in recording["steps"]} >= {"place", "stack_on", "in_box", "out_of_the_way"}
    assert any(not alone for a, *_, alone in recording["steps"] if a == "in_box")
    covered = {name for d in recording["decisions"] for name in d}
    assert {"place_xy", "place_xyz", "place_both", "stack_on", "into_box", "into_box_kept"} <= covered
    assert decisions(recording["steps"]) == recording["decisions"]


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    drawn = steps()
    RECORDING.write_text(json.dumps({"steps": drawn, "decisions": decisions(drawn)}, indent=0) + "\n")
    print(f"recorded {len(drawn)} steps to {RECORDING}")
