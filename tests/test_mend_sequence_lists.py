"""One names-and-targets detection (`decompose.sequence_lists`) and one point test (`decompose.is_position`) serve
`sequence_params`, `cover` and `skill_validation.pairing_problems`: their answers are the ones the separate
copies gave, checked against those copies (kept here as oracles) on generated run() defaults."""

from __future__ import annotations

import random
from typing import Any

from rvlab.agents import prompts
from rvlab.agents.decompose import is_position, sequence_lists, sequence_params
from rvlab.agents.skill_validation import pairing_problems


def _old_sequence_params(params: dict[str, Any]) -> tuple[str, str, list[str], list[list[float]]] | None:
    names = [(k, v) for k, v in params.items()
             if isinstance(v, list) and len(v) >= 2 and all(isinstance(n, str) for n in v)]
    targets = [(k, v) for k, v in params.items()
               if isinstance(v, list) and len(v) >= 2 and all(isinstance(t, list) and len(t) in (2, 3) and
                                                              all(isinstance(c, (int, float)) for c in t) for t in v)]
    if len(names) != 1 or len(targets) != 1 or len(names[0][1]) != len(targets[0][1]):
        return None
    return names[0][0], targets[0][0], list(names[0][1]), [list(t) for t in targets[0][1]]


def _old_is_point(value: Any) -> bool:
    return (isinstance(value, list) and len(value) in (2, 3)
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in value))


def _old_pairing_found(params: dict[str, Any]) -> bool:
    names = [(k, v) for k, v in params.items() if isinstance(v, list) and v and all(isinstance(n, str) for n in v)]
    spots = [(k, v) for k, v in params.items() if isinstance(v, list) and v and all(_old_is_point(t) for t in v)]
    return not (len(names) != 1 or len(spots) != 1 or len(names[0][1]) == len(spots[0][1]))


def _coord(rng: random.Random) -> Any:
    return rng.choice([rng.uniform(-1, 1)] * 6 + [rng.randint(-2, 2), rng.random() < 0.5])


def _point(rng: random.Random) -> Any:
    if rng.random() < 0.05:
        return (_coord(rng), _coord(rng))
    return [_coord(rng) for _ in range(rng.choice([1, 2, 2, 2, 3, 3, 3, 4]))]


def _value(rng: random.Random) -> Any:
    size = rng.choice([0, 1, 2, 2, 3, 4])
    kind = rng.choice([0, 0, 1, 1, 1, 2, 3, 4, 5, 6])
    if kind == 0:
        return [rng.choice(["cube_red", "cube_blue", "cube_green"]) for _ in range(size)]
    if kind == 1:
        return [_point(rng) for _ in range(size)]
    if kind == 2:
        return [rng.choice([_point(rng), "cube_red"]) for _ in range(size)]
    return [_point(rng), "cube_red", _coord(rng), None][kind - 3]


def _defaults(n: int, seed: int) -> list[dict[str, Any]]:
    rng = random.Random(seed)
    keys = ["cubes", "names", "targets", "spots", "z", "cube_name"]
    return [{k: _value(rng) for k in rng.sample(keys, rng.randint(0, 4))} for _ in range(n)]


CASES = _defaults(3000, 7)


def test_the_cases_reach_every_answer() -> None:
    assert sum(_old_sequence_params(p) is not None for p in CASES) > 20
    assert sum(_old_pairing_found(p) for p in CASES) > 20


def test_sequence_params_answers_as_before() -> None:
    for params in CASES:
        assert sequence_params(prompts.SkillInfo("run", params=dict(params))) == _old_sequence_params(params), params


def test_pairing_problems_fires_as_before() -> None:
    for params in CASES:
        assert bool(pairing_problems(params)) == _old_pairing_found(params), params


def test_is_position_is_the_old_point_test() -> None:
    rng = random.Random(11)
    for v in [_point(rng) for _ in range(500)] + [_value(rng) for _ in range(500)]:
        assert is_position(v) == _old_is_point(v), v


def test_pairing_wording_is_unchanged() -> None:
    params = {"cubes": ["cube_red", "cube_blue", "cube_green"], "targets": [[0.5, 0.1], [0.5, -0.1]]}
    assert pairing_problems(params, [(0.5, 0.1, 0.025), (0.5, -0.1, 0.025), (0.5, 0.1, 0.075)]) == [
        "run()'s default targets has 2 entries for the 3 names in cubes, so cube_green would get no target: use "
        "targets=[[0.5, 0.1, 0.025], [0.5, -0.1, 0.025], [0.5, 0.1, 0.075]], the sub-goals' target centres in "
        "their order"]


def test_sequence_lists_keeps_unequal_lengths() -> None:
    params = {"cubes": ["cube_red", "cube_blue"], "targets": [[0.5, 0.1]], "z": 0.1}
    assert sequence_lists(params) == (("cubes", ["cube_red", "cube_blue"]), ("targets", [[0.5, 0.1]]))
    assert sequence_lists(params, min_len=2) is None
    assert sequence_params(prompts.SkillInfo("run", params=params)) is None
