"""LLM-written checks are mended where a small model's intent is not in doubt (it repeated both mistakes after
three asks with the problem named); a person's checks are refused instead, and every mend is shown."""

from __future__ import annotations

import json

from rvlab.agents import curriculum as cur
from rvlab.goals.repair import repair_checks
from test_agents_support import scene

TOWER = [{"check": "on_table", "obj": "cube_red"}, {"check": "on_table", "obj": "cube_green"},
         {"check": "on_table", "obj": "cube_blue"},
         {"check": "stack", "objs": ["cube_red", "cube_green", "cube_blue"]}]


def test_on_table_of_an_object_another_check_puts_elsewhere_is_dropped():
    mended, notes = repair_checks(TOWER)
    assert mended == [TOWER[0], TOWER[3]]
    assert notes == [f"dropped on_table(obj={n}): another check puts it on an object, in the box or up"
                     for n in ("cube_green", "cube_blue")]


def test_at_the_table_top_reads_as_resting_on_the_table():
    mended, notes = repair_checks([{"check": "at", "obj": "cube_red", "xyz": [0.4, 0.1, 0.0], "tol": 0.02}])
    assert mended == [{"check": "near_xy", "obj": "cube_red", "xy": [0.4, 0.1], "tol": 0.02},
                      {"check": "on_table", "obj": "cube_red", "tol": 0.02}]
    assert notes and "the table top" in notes[0]
    kept = [{"check": "at", "obj": "cube_red", "xyz": [0.4, 0.1, 0.075]}, {"check": "on_table", "obj": "cube_blue"}]
    assert repair_checks(kept) == (kept, [])


def test_llm_replies_are_mended_and_say_so_but_given_checks_are_refused():
    reply = json.dumps({"name": "tower", "description": "a tower", "success_criteria": "stacked", "difficulty": 3,
                        "checks": TOWER + [{"check": "unchanged", "except": ["cube_green", "cube_blue"]}]})
    proposal, problems = cur.parse_proposal(reply, scene(), require_checks=False, source="user")
    assert problems == [] and proposal is not None
    assert [c["check"] for c in proposal.checks] == ["on_table", "stack", "unchanged"]
    assert len(proposal.repairs) == 2 and cur.TaskProposal.from_dict(proposal.to_dict()).repairs == proposal.repairs
    given = cur.TaskProposal("tower", "a tower", "", [dict(c) for c in TOWER], 3)
    assert any("contradicts" in p for p in cur.validate_proposal(given, scene(), require_checks=False))
