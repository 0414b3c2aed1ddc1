"""A literal [x, y] in run()'s body at the spot where an object stands now is refused (the skill would work on
that layout only), except at a spot the task's own checks fix: those spots are the predicates' declared
fixed points (`skill_validation.fixed_spots`, as the solver reads them), so a relational check's computed
point is the task's number as much as an `at` or `near_xy` target is."""

from __future__ import annotations

import pytest
from test_agents_support import scene

from rvlab.agents.skill_validation import fixed_position_problems, fixed_spots

OBS = scene()  # cube_red, cube_green, cube_blue, cube_yellow and a box


def _xy(name: str) -> list[float]:
    return [round(v, 4) for v in OBS["objects"][name]["position"][:2]]


def _body(point: list[float]) -> str:
    return ('SKILL_METADATA = {"name": "go_there", "description": "d", "tags": []}\n\n'
            f'def run(robot):\n    robot.move_ee({point + [0.2]!r})\n    return True\n')


def test_a_spot_where_an_object_stands_is_refused_unless_a_check_fixes_it():
    spot = _xy("cube_yellow")
    refused = fixed_position_problems(_body(spot), OBS, [{"check": "on_top", "a": "cube_red", "b": "cube_green"}])
    assert len(refused) == 1 and refused[0].startswith("line 4: ")
    for fixing in ({"check": "near_xy", "obj": "cube_red", "xy": spot},
                   {"check": "at", "obj": "cube_red", "xyz": spot + [0.025]},
                   {"check": "between", "obj": "cube_red", "a": "cube_blue", "b": "cube_yellow", "frac": 1.0},
                   {"check": "offset", "obj": "cube_red", "ref": "cube_yellow", "d": 0.0001, "direction": "+x"}):
        assert fixed_position_problems(_body(spot), OBS, [fixing]) == [], fixing


def test_the_fixed_spots_are_the_predicates_own_points():
    b, y = _xy("cube_blue"), _xy("cube_yellow")
    (mid,) = fixed_spots([{"check": "between", "obj": "cube_red", "a": "cube_blue", "b": "cube_yellow"}], OBS)
    assert mid == pytest.approx(((b[0] + y[0]) / 2, (b[1] + y[1]) / 2), abs=1e-4)
    assert fixed_spots([{"check": "in_box", "obj": "cube_red"}, {"check": "unchanged", "objs": ["cube_blue"]}],
                       OBS) == []
    assert fixed_spots([{"check": "near_xy", "obj": "cube_gone", "xy": [0.5, 0.1]}, {"check": "nope"}], OBS) == \
        [(0.5, 0.1)]  # a name the scene lacks is validation's to name; an unknown predicate fixes nothing
