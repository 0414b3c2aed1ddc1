"""Helpers for the goal model's tests (no tests here): the recorded goals (every task of the held-out suites,
every rung of the ladder on seeded layouts of each scene), and an independent brute-force search for a
placement of one object that meets every check of a goal.

The brute force is independent of the solver on purpose: it shares only the predicates' own evaluation (what a
check means), not the solver's candidates, relaxation or margins.
"""

from __future__ import annotations

import copy
from typing import Any, Iterable, Mapping, Sequence

from pathlib import Path

from rvlab.goals.geometry import half_extents_xy
from rvlab.goals.plausible import overlapping
from rvlab.goals.predicates import REGISTRY, normalize
from rvlab.sim.scene import WORKSPACE_X, WORKSPACE_Y

REPO = Path(__file__).resolve().parents[1]
SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")


def suite_tasks() -> list[tuple[str, Any]]:
    """(suite name, task) for every task of the held-out suites (read-only: nothing may be tuned to them)."""
    from rvlab.tasks.taskfile import load_task_file
    return [(path.stem, task) for path in sorted((REPO / "scenes" / "suites").glob("*.toml"))
            for task in load_task_file(path).tasks]


def suite_goal(task: Any) -> tuple[list[Any], dict[str, Any]]:
    """A suite task's checks as a run prepares them, and the layout it starts from."""
    from rvlab.goals.observe import seeded_observation
    from rvlab.tasks import given
    obs = seeded_observation(task.scene or "tabletop", task.seed)
    return list(given.prepare(task, obs, source="suite").proposal.checks), obs


def ladder_goals(scene: str, seed: int | None) -> tuple[list[list[Any]], dict[str, Any]]:
    """The checks of every ladder rung that builds on this layout, and the layout."""
    from rvlab.agents.ladder import LADDER
    from rvlab.goals.observe import seeded_observation
    obs = seeded_observation(scene, seed)
    goals = []
    for name, build in LADDER:
        proposal = build(obs, None, name)
        if proposal is not None:
            goals.append(list(proposal["checks"] if isinstance(proposal, dict) else proposal.checks))
    return goals, obs


def normalised(checks: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    out = [normalize(c)[0] for c in checks]
    assert all(c.get("check") in REGISTRY for c in out), out
    return out


def passes(checks: Sequence[Mapping[str, Any]], pre: Mapping[str, Any], post: Mapping[str, Any]) -> bool:
    return all(REGISTRY[c["check"]].evaluate(c, pre, post).passed for c in normalised(checks))


def _rests(obs: Mapping[str, Any], obj: str) -> list[tuple[float, Any]]:
    """Every height `obj` can rest at, each with the test of a centre that rests there (the table anywhere,
    the box floor inside the box, another object's top over that object)."""
    o = obs["objects"][obj]
    h, (hx, hy) = o["size"][2], (o["size"][0] / 2, o["size"][1] / 2)
    out: list[tuple[float, Any]] = [(h / 2, lambda x, y: True)]
    box = obs.get("box")
    if box:
        (bx, by, floor), (ix, iy, _) = box["position"], box["size"]
        out.append((floor + h / 2, lambda x, y: abs(x - bx) <= ix / 2 and abs(y - by) <= iy / 2))
    for n, q in obs["objects"].items():
        if n == obj:
            continue
        (qx, qy), (px, py, pz) = half_extents_xy(q), q["position"]
        out.append((pz + q["size"][2] / 2 + h / 2,
                    lambda x, y, px=px, py=py, qx=qx, qy=qy: abs(x - px) < qx + hx and abs(y - py) < qy + hy))
    return out


def brute_force(checks: Sequence[Mapping[str, Any]], obs: Mapping[str, Any], obj: str,
                extra_xy: Iterable[tuple[float, float]] = (), step: float = 0.005) -> list[float] | None:
    """A centre for `obj` (everything else where it is) at which every check passes, resting on something and
    intersecting no other object: every point of a `step` grid over the workspace and `extra_xy`, at every
    height it can rest at (the table, the box floor, the top of any other object). None when there is none."""
    checks = normalised(checks)
    xs = [WORKSPACE_X[0] + step * i for i in range(int(round((WORKSPACE_X[1] - WORKSPACE_X[0]) / step)) + 1)]
    ys = [WORKSPACE_Y[0] + step * i for i in range(int(round((WORKSPACE_Y[1] - WORKSPACE_Y[0]) / step)) + 1)]
    points = list(extra_xy) + [(x, y) for x in xs for y in ys]
    post = copy.deepcopy(dict(obs))
    post["holding"] = None
    me = post["objects"][obj]
    me["yaw"] = 0.0
    others = [n for n in post["objects"] if n != obj]
    for z, rests in _rests(obs, obj):
        for x, y in points:
            if not rests(x, y):
                continue
            me["position"] = [x, y, z]
            if any(overlapping(post, obj, n) for n in others):
                continue
            if all(REGISTRY[c["check"]].evaluate(c, obs, post).passed for c in checks):
                return [x, y, z]
    return None
