"""`rvlab bench planner`: how general the goal solver is, judged on generated goals (rvlab.goals.generate).

Every draw is solved (rvlab.goals.solver) and judged on the solver's predicted final state: the goal's checks
evaluated with each moved object at its target. Figures: the share of satisfiable draws solved (a draw is
satisfiable when it has a witness, or the solver solved it), the share declared unsatisfiable, silent failures
(sub-goals given but a check fails on the predicted state, or bodies intersect there, or one floats: must
be 0), and the solver's time per goal. Then
`--execute M` of the solved draws are run in physics: the solver's moves, each one call of the seed skill
`pick_and_place_cube` inside the sandbox (a move onto supports reads where the supports really are), and
the goal's checks judged on the real final observation. No LLM anywhere.

One draw in `PUSH_EVERY` is a push goal (rvlab.goals.generate_push: the workshop's block too wide to grasp,
pushed across the reachable table, to a spot a cube no check names stands on, a cube near a fixture), drawn from
a stream of its own so the placement draws are the same sequence as before; `by_kind` gives the figures of each.
A predicted state with such an object off the table is a silent failure (rvlab.goals.plausible.lifted_pushed).
Physics executes only draws whose moves are all pick-and-places (the seed skill cannot push).
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from rvlab.config import Settings
from rvlab.goals.generate import DrawnGoal, draw_goal
from rvlab.goals.generate_push import draw_push_goal
from rvlab.goals.geometry import pushed_only
from rvlab.goals.plausible import collisions, lifted_pushed, unsupported
from rvlab.goals.predicates import REGISTRY, CheckResult, evaluate
from rvlab.goals.solver import Solution, solve

TARGET_SOLVED = 0.97
TARGET_EXECUTED = 0.95
TARGET_MS = 20.0
PUSH_EVERY = 5  # one draw in five is a push goal

EXECUTOR = '''
SKILL_METADATA = {"name": "goal_moves", "description": "Runs a solver's moves with the seed skill.", "tags": []}


def run(robot, moves=[]):
    ok = True
    for m in moves:
        target = m["target"]
        xy, z = [target[0], target[1]], target[2]
        if m["supports"]:
            objects = robot.get_observation()["objects"]
            size = objects[m["obj"]]["size"][2]
            xs = [objects[s]["position"][0] for s in m["supports"]]
            ys = [objects[s]["position"][1] for s in m["supports"]]
            tops = [objects[s]["position"][2] + objects[s]["size"][2] / 2 for s in m["supports"]]
            xy, z = [sum(xs) / len(xs), sum(ys) / len(ys)], max(tops) + size / 2
        if not skills.call("pick_and_place_cube", cube_name=m["obj"], target_xy=xy, target_z=z, target_yaw=0.0):
            robot.log("pick_and_place_cube reported a miss for " + m["obj"])
            ok = False
    return ok
'''


class GoalLab:
    """One world and one sandbox runner per scene, laid out again for each draw's seed."""

    def __init__(self) -> None:
        self.worlds: dict[str, Any] = {}
        self.runners: dict[str, Any] = {}

    def observation(self, scene: str, seed: int) -> dict[str, Any]:
        from rvlab.config import SandboxSettings
        from rvlab.sandbox.runner import SandboxRunner
        from rvlab.sandbox.sources import DirectorySkillSource, seed_skills_dir
        from rvlab.sim.world import World

        if scene not in self.worlds:
            self.worlds[scene] = World(scene, seed=seed)
            self.runners[scene] = SandboxRunner(self.worlds[scene], SandboxSettings(),
                                                DirectorySkillSource(seed_skills_dir()))
        else:
            self.worlds[scene].relayout(seed)
        return self.worlds[scene].observation()

    def execute(self, scene: str, solution: Solution) -> Any:
        """Run the solution's moves on the world as laid out by the last `observation` call."""
        moves = [m.to_dict() for m in solution.moves]
        return self.runners[scene].run(EXECUTOR, {"moves": moves})

    def close(self) -> None:
        for runner in self.runners.values():
            runner.close()
        for world in self.worlds.values():
            world.close()


@dataclass
class Executed:
    passed: bool
    results: list[CheckResult] = field(default_factory=list)
    ended: str = ""
    logs: list[str] = field(default_factory=list)


def execute_draw(lab: GoalLab, draw: DrawnGoal) -> tuple[Solution, Executed | None]:
    """Solve the draw on the real world's observation, run the moves, judge the checks on what happened."""
    obs = lab.observation(draw.scene, draw.seed)
    solution = solve(draw.checks, obs)
    if solution.status != "solved":
        return solution, None
    result = lab.execute(draw.scene, solution)
    if result.ended != "returned":
        return solution, Executed(False, [], result.ended, list(result.logs))
    results = [evaluate(c, result.pre, result.post) for c in draw.checks]
    return solution, Executed(all(r.passed for r in results), results, result.ended, list(result.logs))


def predicted_ok(draw: DrawnGoal, solution: Solution) -> bool:
    """Every check passes on the predicted state, no bodies intersect there and nothing floats."""
    post = solution.predicted
    assert post is not None
    skill = set(solution.left)  # a partial plan's checks the skill achieves (a joint, a yaw): not predicted
    return all(REGISTRY[c["check"]].evaluate(c, draw.observation, post).passed
               for k, c in enumerate(draw.checks) if k not in skill) and \
        not collisions(post) and not unsupported(post) and not lifted_pushed(post)


def run_planner_bench(draws: int, execute: int, seed: int = 0,
                      progress: Callable[[str, int, int], None] | None = None) -> dict[str, Any]:
    rng, push_rng = random.Random(seed), random.Random(seed + 2)
    counts = {"solved": 0, "partial": 0, "unsatisfiable": 0, "left_to_skill": 0, "invalid": 0}
    witness_draws = witness_solved = silent = 0
    unsound: list[dict[str, Any]] = []
    times: list[float] = []
    solved_draws: list[DrawnGoal] = []
    placing: list[DrawnGoal] = []  # the solved draws whose moves are all pick-and-places: physics can run them
    kinds = {k: {"draws": 0, "witness": 0, "witness_solved": 0, "solved": 0, "silent_failures": 0}
             for k in ("placement", "push")}
    for i in range(draws):
        kind = "push" if i % PUSH_EVERY == PUSH_EVERY - 1 else "placement"
        draw = draw_push_goal(push_rng) if kind == "push" else draw_goal(rng)
        t0 = time.perf_counter()
        solution = solve(draw.checks, draw.observation)
        times.append((time.perf_counter() - t0) * 1000)
        counts[solution.status] += 1
        witness_draws += draw.witness is not None
        k = kinds[kind]
        k["draws"] += 1
        k["witness"] += draw.witness is not None
        if solution.status == "solved":
            witness_solved += draw.witness is not None
            k["solved"] += 1
            k["witness_solved"] += draw.witness is not None
            if predicted_ok(draw, solution):
                solved_draws.append(draw)
                if not any(pushed_only(draw.observation["objects"][o]) for o in solution.targets):
                    placing.append(draw)
            else:
                silent += 1
                k["silent_failures"] += 1
        elif solution.status == "unsatisfiable" and draw.witness is not None:
            unsound.append(draw.to_dict())  # a goal with a witness declared impossible: a solver bug
        if progress:
            progress("solve", i + 1, draws)
    satisfiable = witness_draws + sum(1 for d in solved_draws if d.witness is None)
    out: dict[str, Any] = {
        "draws": draws, "seed": seed,
        "solved": counts["solved"], "unsatisfiable": counts["unsatisfiable"],
        "left_to_skill": counts["left_to_skill"],
        "satisfiable": satisfiable,
        "solved_share_of_satisfiable": round(counts["solved"] / satisfiable, 4) if satisfiable else None,
        "witness_solved_share": round(witness_solved / witness_draws, 4) if witness_draws else None,
        "unsatisfiable_share": round(counts["unsatisfiable"] / draws, 4),
        "silent_failures": silent, "unsound_unsatisfiable": len(unsound),
        "ms_per_goal_mean": round(statistics.fmean(times), 3),
        "ms_per_goal_p95": round(sorted(times)[max(0, int(0.95 * len(times)) - 1)], 3),
        "ms_per_goal_max": round(max(times), 3),
        "by_kind": {k: {**v, "witness_solved_share": round(v["witness_solved"] / v["witness"], 4) if v["witness"]
                        else None} for k, v in kinds.items()},
    }
    if execute:
        lab = GoalLab()
        passed = done = 0
        failures: list[dict[str, Any]] = []
        exec_rng = random.Random(seed + 1)
        picked = exec_rng.sample(placing, min(execute, len(placing)))
        t0 = time.perf_counter()
        try:
            for i, draw in enumerate(picked):
                solution, executed = execute_draw(lab, draw)
                done += 1
                if executed is not None and executed.passed:
                    passed += 1
                else:
                    failures.append({**draw.to_dict(), "status": solution.status,
                                     "failed": [r.detail for r in (executed.results if executed else [])
                                                if not r.passed]})
                if progress:
                    progress("execute", i + 1, len(picked))
        finally:
            lab.close()
        out.update({"executed": done, "executed_passed": passed,
                    "executed_pass_rate": round(passed / done, 4) if done else None,
                    "executed_wall_s": round(time.perf_counter() - t0, 1), "executed_failures": failures[:10]})
    out["targets"] = {"solved_share_of_satisfiable": TARGET_SOLVED, "silent_failures": 0,
                      "executed_pass_rate": TARGET_EXECUTED, "ms_per_goal_mean": TARGET_MS}
    return out


def cmd_bench_planner(args: argparse.Namespace, settings: Settings) -> int:
    from rvlab.usage import UsageError

    if args.draws < 1:
        raise UsageError("--draws must be at least 1")
    if args.execute < 0:
        raise UsageError("--execute must be 0 or more")

    def progress(stage: str, done: int, total: int) -> None:
        if sys.stderr.isatty() or done == total or done % 100 == 0:
            print(f"\rbench planner: {stage} {done}/{total}", end="" if done < total else "\n", file=sys.stderr,
                  flush=True)

    result = run_planner_bench(args.draws, args.execute, args.seed, progress)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            if key != "executed_failures":
                print(f"{key:30} {value}")
        for failure in result.get("executed_failures", []):
            print(f"executed failure: {json.dumps(failure)}")
    return 0
