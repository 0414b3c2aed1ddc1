"""rvlab.goals.args: a check's argument values, validated with problems that name what is allowed."""

from __future__ import annotations

from rvlab.goals import vocabulary as ck
from rvlab.goals.args import is_number


def test_a_number_is_a_finite_int_or_float_a_float_can_hold():
    assert is_number(0.5) and is_number(-3) and is_number(10 ** 300)
    assert not any(is_number(v) for v in (True, "0.5", float("nan"), float("inf"), 10 ** 400, None))


def test_huge_numbers_are_refused_and_quoted_short():
    huge = 10 ** 400  # JSON allows it; no float holds it
    _, problems = ck.validate_checks([{"check": "at", "obj": "cube_red", "xyz": [huge, 0, 0.025]}], ["cube_red"])
    assert problems and "xyz" in problems[0] and len(problems[0]) < 200
    _, problems = ck.validate_checks([{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0], "tol": 10 ** 300}],
                                     ["cube_red"])
    assert problems and "out of range" in problems[0] and len(problems[0]) < 200
