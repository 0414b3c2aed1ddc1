"""Generated goals executed in physics: the solver's moves, each one call of the seed skill
`pick_and_place_cube` in the sandbox (no LLM, no teleporting), pass every check of the goal on the real final
observation. A handful of draws (the benchmark, `rvlab bench planner --execute M`, runs more) and the issue's
two probes: an offset beside a kept neighbour without `aligned`, and an order of three objects with no spots.
"""

from __future__ import annotations

import random

import pytest

from rvlab.bench.planner import GoalLab, execute_draw
from rvlab.goals.generate import DrawnGoal, draw_goal
from rvlab.goals.predicates import REGISTRY

DRAWS = 5


@pytest.fixture(scope="module")
def lab():
    lab = GoalLab()
    yield lab
    lab.close()


def _drawn() -> list[DrawnGoal]:
    rng = random.Random(28)
    return [draw_goal(rng, blind_share=0.0) for _ in range(DRAWS)]


@pytest.mark.parametrize("index", range(DRAWS))
def test_a_drawn_goal_executed_with_the_seed_skill_passes_its_checks(lab, index):
    draw = _drawn()[index]
    solution, executed = execute_draw(lab, draw)
    assert solution.status == "solved", solution.to_dict()
    assert executed is not None and executed.ended == "returned", executed
    failed = [r.detail for r in executed.results if not r.passed]
    assert executed.passed, (draw.to_dict(), solution.to_dict(), failed, executed.logs)


def _probe(lab, scene: str, seed: int, checks: list[dict]) -> None:
    draw = DrawnGoal(scene, seed, {}, checks, None)
    solution, executed = execute_draw(lab, draw)
    assert solution.status == "solved" and solution.moves, solution.to_dict()
    assert executed is not None and executed.passed, ([r.detail for r in executed.results if not r.passed],
                                                      executed.logs)


def test_probe_beside_a_kept_neighbour_without_aligned_in_physics(lab):
    _probe(lab, "tabletop", 11, [{"check": "spacing", "objs": ["cube_green", "cube_red"], "d": 0.09, "axis": "x"},
                                 {"check": "order", "objs": ["cube_green", "cube_red"], "axis": "x"},
                                 {"check": "unchanged", "objs": ["cube_green"]}])


def test_probe_order_of_three_with_no_spots_in_physics(lab):
    obs = lab.observation("six_cubes", 4)
    names = sorted(list(obs["objects"])[:3], key=lambda n: -obs["objects"][n]["position"][1])
    _probe(lab, "six_cubes", 4, [{"check": "order", "objs": names, "axis": "y", "min_gap": 0.05},
                                 {"check": "unchanged", "except": names}])
    assert REGISTRY["order"].moved({"objs": names}) == names
