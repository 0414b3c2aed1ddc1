"""Start-place goals (rvlab.goals.predicates_start_places, rvlab.goals.generate_start_places): a swap, a place
another object leaves, a move closer to or further from another object. Generated goals hold in their witness,
the solver solves every one, the seed skill achieves them in physics, every generated phrasing is read by the
phrase rules into what was meant, and the goals the start scene cannot hold are refused with the reason."""

from __future__ import annotations

import random

import pytest

from rvlab.agents.curriculum import geometry_problems, unsatisfiable
from rvlab.bench.planner import GoalLab, execute_draw
from rvlab.bench.words_judge import judge, skill_part
from rvlab.goals.generate_start_places import KINDS, draw_start_place_goal
from rvlab.goals.observe import moved_to, seeded_observation
from rvlab.goals.phrases.requests import checks_from_request
from rvlab.goals.phrasing import phrasings
from rvlab.goals.predicates import REGISTRY, normalize
from rvlab.goals.solver import solve

OBS = seeded_observation("tabletop", 0)
NAMES = list(OBS["objects"])


def _norm(check: dict) -> dict:
    out, problems = normalize(check, NAMES)
    assert not problems, problems
    return out


def _draws(seed: int, n: int) -> list:
    rng = random.Random(seed)
    return [draw_start_place_goal(rng) for _ in range(n)]


def test_a_swap_holds_when_each_object_stands_where_the_other_started():
    red, blue = OBS["objects"]["cube_red"]["position"], OBS["objects"]["cube_blue"]["position"]
    swap = _norm({"check": "swap", "a": "cube_red", "b": "cube_blue"})
    assert not REGISTRY["swap"].evaluate(swap, OBS, OBS).passed
    assert REGISTRY["swap"].evaluate(swap, OBS, moved_to(OBS, {"cube_red": blue, "cube_blue": red})).passed
    # one of them moved is no swap; nor is the red cube on top of where the blue one stood
    assert not REGISTRY["swap"].evaluate(swap, OBS, moved_to(OBS, {"cube_red": blue})).passed
    on_top = [blue[0], blue[1], blue[2] + 0.05]
    assert not REGISTRY["swap"].evaluate(swap, OBS, moved_to(OBS, {"cube_red": on_top, "cube_blue": red})).passed


def test_a_move_closer_lands_on_the_line_to_the_reference_and_further_away_on_the_other_side():
    (ox, oy), (rx, ry) = OBS["objects"]["cube_red"]["position"][:2], OBS["objects"]["cube_blue"]["position"][:2]
    closer = _norm({"check": "closer_to", "obj": "cube_red", "ref": "cube_blue", "d": 0.05})
    ((_, (x, y, z)),) = REGISTRY["closer_to"].targets(closer, OBS)
    assert z is None
    start_gap = ((rx - ox) ** 2 + (ry - oy) ** 2) ** 0.5
    assert ((rx - x) ** 2 + (ry - y) ** 2) ** 0.5 == pytest.approx(start_gap - 0.05, abs=1e-9)
    further = _norm({"check": "further_from", "obj": "cube_red", "ref": "cube_blue", "d": 0.05})
    ((_, (fx, fy, _)),) = REGISTRY["further_from"].targets(further, OBS)
    assert ((rx - fx) ** 2 + (ry - fy) ** 2) ** 0.5 == pytest.approx(start_gap + 0.05, abs=1e-9)


def test_goals_the_start_scene_cannot_hold_are_refused_with_the_reason():
    (ox, oy), (rx, ry) = OBS["objects"]["cube_red"]["position"][:2], OBS["objects"]["cube_blue"]["position"][:2]
    gap = ((rx - ox) ** 2 + (ry - oy) ** 2) ** 0.5
    past = _norm({"check": "closer_to", "obj": "cube_red", "ref": "cube_blue", "d": round(gap + 0.05, 2)})
    assert any("cannot move" in p for p in geometry_problems([past], OBS))
    _, problems = normalize({"check": "swap", "a": "cube_red", "b": "cube_red"}, NAMES)
    assert problems
    # the place of an object that is kept: no final state holds both
    kept = [_norm({"check": "in_place_of", "obj": "cube_red", "ref": "cube_blue"}),
            _norm({"check": "unchanged", "except": ["cube_red"]})]
    assert unsatisfiable(kept, OBS)


def test_the_object_whose_place_is_taken_is_moved_out_of_it():
    checks = [_norm({"check": "in_place_of", "obj": "cube_red", "ref": "cube_blue"})]
    assert set(REGISTRY["in_place_of"].moved(checks[0])) == {"cube_red", "cube_blue"}
    solution = solve(checks, OBS)
    assert solution.status == "solved"
    assert {m.obj for m in solution.moves} == {"cube_red", "cube_blue"}


def test_generated_start_place_goals_hold_in_their_witness_and_the_solver_solves_each():
    draws = _draws(24, 60)
    assert {d.checks[0]["check"] for d in draws} == set(KINDS)
    for d in draws:
        post = moved_to(d.observation, d.witness)
        assert all(REGISTRY[c["check"]].evaluate(c, d.observation, post).passed for c in d.checks), d.to_dict()
        assert not all(REGISTRY[c["check"]].evaluate(c, d.observation, d.observation).passed for c in d.checks)
        solution = solve(d.checks, d.observation)
        assert solution.status == "solved", (d.to_dict(), solution.to_dict())


def test_every_generated_phrasing_of_a_start_place_goal_is_read_by_the_rules_as_meant():
    for i, d in enumerate(_draws(5, 25)):
        left = skill_part(d.checks, d.observation)
        for p in phrasings(d, random.Random(i), 2):
            derived = checks_from_request(p.text, d.observation)
            assert derived, p.text
            assert judge(p.intended, derived, d.observation, left).outcome == "meant", (p.text, derived)


def test_plural_pairs_are_read_as_the_two_objects_of_a_pair_template():
    derived = checks_from_request("swap the red and blue cubes", OBS)
    assert derived is not None and derived[0] == _norm({"check": "swap", "a": "cube_red", "b": "cube_blue"})
    # three objects are no pair: not read, so it goes to the model
    assert checks_from_request("swap the red, green and blue cubes", OBS) is None


@pytest.fixture(scope="module")
def lab():
    lab = GoalLab()
    yield lab
    lab.close()


@pytest.mark.parametrize("kind", KINDS)
def test_a_generated_start_place_goal_executed_with_the_seed_skill_passes_its_checks(lab, kind):
    draw = next(d for d in _draws(28, 40) if d.checks[0]["check"] == kind)
    solution, executed = execute_draw(lab, draw)
    assert solution.status == "solved", solution.to_dict()
    assert executed is not None and executed.passed, ([r.detail for r in executed.results if not r.passed],
                                                      executed.logs)
