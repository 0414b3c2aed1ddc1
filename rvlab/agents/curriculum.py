"""The curriculum agent: proposes the next task as JSON, validated before anything runs.

Why validation matters here: a small model invents object names, puts targets outside the reachable
workspace or on top of each other, and re-proposes what it already did. Each of those is caught from the
proposal and the current observation alone, and the model is re-asked with the problems spelled out
(which is cheaper than a failed execution). A person's typed task is read by `rvlab.agents.words`, which asks
this agent for the pieces the phrase rules (`rvlab.goals.phrases.requests`) do not read.

API: `Curriculum(llm, settings).propose(observation, library, completed, failed) -> ProposalResult`,
`parse_proposal`, `validate_proposal`, `geometry_problems`. The proposal itself (`TaskProposal`,
`ProposalResult`, `PROPOSAL_SCHEMA`, `proposal_from_data`) is `rvlab.agents.proposal`, the table geometry
(`free_spots`, `find_layout`, the workspace) `rvlab.goals.table`, the typed-request rules
`rvlab.goals.phrases.requests`; their names are re-exported here for existing callers.
"""

from __future__ import annotations

import json
import math
from typing import Any, Callable, Iterable, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.agents.ladder import next_rung
from rvlab.agents.llm.base import LLMBackend, TokenCallback
from rvlab.agents.proposal import (NAME_RE, PROPOSAL_SCHEMA, ProposalResult, TaskProposal, proposal_from_data,
                                   task_from_text, user_proposal, user_task_name)
from rvlab.agents.request_examples import examples_text
from rvlab.agents.scene_schema import proposal_schema, request_schema
from rvlab.agents.structures import composite_proposal
from rvlab.config import Settings
from rvlab.goals import vocabulary as ck
from rvlab.goals import selectors
from rvlab.goals.check import parse_check
from rvlab.goals.args import said_quantity
from rvlab.goals.geometry import resting_z
from rvlab.goals.grounding import CONVENTIONS, ground
from rvlab.goals.goal import known_objects
from rvlab.goals.phrases.requests import checks_from_request, resolve_object
from rvlab.goals.predicates import REGISTRY, named_point, rest_places
from rvlab.goals.repair import repair_checks
from rvlab.goals.solver import conflict
from rvlab.goals.table import BOX_WALL, FINGER_CLEARANCE, TABLE_Z, WORKSPACE_X, WORKSPACE_Y, find_layout, free_spots

__all__ = [  # defined elsewhere, kept importable from here (rvlab.loop, rvlab.tui, rvlab.headless, tests)
    "TaskProposal", "ProposalResult", "PROPOSAL_SCHEMA", "NAME_RE", "proposal_from_data", "task_from_text",
    "WORKSPACE_X", "WORKSPACE_Y", "TABLE_Z", "FINGER_CLEARANCE", "BOX_WALL", "find_layout", "free_spots",
    "resolve_object", "checks_from_request", "user_task_name",
    # defined here
    "CurriculumError", "MAX_ASKS", "Curriculum", "build_prompt", "parse_proposal", "validate_proposal",
    "geometry_problems", "novelty_problems", "NOVELTY_MAX_SIMILARITY", "Similar", "task_names", "ladder_proposal",
    "ladder_done",
]

Obs = Mapping[str, Any]

MAX_ASKS = 3


class CurriculumError(RuntimeError):
    """No valid proposal after re-asking; carries the last problems."""


# ------------------------------------------------------------------------------------------- prompt

def task_names(items: Iterable[Any]) -> list[str]:
    """Task names from what the loop keeps: names, (name, reason) pairs or {"name": ...} records; in order,
    repeats kept (a task that failed twice counts twice)."""
    return [str(i[0]) if isinstance(i, (tuple, list)) else str(i.get("name")) if isinstance(i, Mapping) else str(i)
            for i in items]


def ladder_proposal(obs: Obs, completed: Iterable[Any] = (), failed: Iterable[Any] = ()) -> "TaskProposal | None":
    """The ladder's next task for this scene as a proposal labelled `source: ladder` (None: nothing left)."""
    rung = next_rung(obs, task_names(completed), task_names(failed))
    return proposal_from_data(rung, source="ladder")[0] if rung is not None else None


def ladder_done(obs: Obs, completed: Iterable[Any] = (), failed: Iterable[Any] = ()) -> bool:
    """True when the ladder has no task left for this scene (every rung completed or retried)."""
    return ladder_proposal(obs, completed, failed) is None


def _next_example(obs: Obs, completed: Iterable[Any] = (), failed: Iterable[Any] = (), seed: int = 0,
                  min_difficulty: int = 0) -> dict[str, Any] | None:
    """The ladder's next task for this scene, else (past the ladder) a new composite of the parts the ladder
    taught (`rvlab.agents.structures`); None when neither fits."""
    proposal = next_rung(obs, task_names(completed), task_names(failed))
    return proposal if proposal is not None else composite_proposal(obs, seed, min_difficulty)


def _fixed_example(obs: Obs) -> dict[str, Any]:
    """The same stack-two example every time (`loop.curriculum_example = fixed`, or when neither a rung nor a
    composite fits), with real object names so a small model never needs to invent any."""
    names = [n for n, o in (obs.get("objects") or {}).items() if o.get("shape", "box") == "box"] or \
        list(obs.get("objects") or {}) or ["cube_a", "cube_b"]
    a, b = names[0], names[1 % len(names)]
    return {"name": "stack_two_cubes", "description": f"Put {a} on top of {b}.",
            "success_criteria": f"{a} rests centred on {b}; nothing else moves.",
            "checks": [{"check": "on_top", "a": a, "b": b, "tol": 0.01},
                       {"check": "unchanged", "except": [a], "tol": 0.01}],
            "difficulty": 3, "required_skills": ["pick_and_place_cube"]}


def _task_list(items: Iterable[Any]) -> str:
    lines = []
    for item in items:
        if isinstance(item, (tuple, list)) and item:
            name, reason = str(item[0]), prompts.one_line(item[1] if len(item) > 1 else "", 160)
            lines.append(f"- {name}: {reason}" if reason else f"- {name}")
        else:
            lines.append(f"- {item}")
    return "\n".join(lines) if lines else "(none)"


def build_prompt(observation: Obs, library: Iterable[Any] = (), completed: Iterable[str] = (),
                 failed: Iterable[Any] = (), *, problems: Sequence[str] = (), previous: str = "",
                 request: str = "", example_mode: str = "next_rung", example_seed: int = 0,
                 min_difficulty: int = 0, request_examples: str = "fixed") -> str:
    """Render `prompts/curriculum.txt`, or `prompts/request.txt` for a person's request (`request_examples`:
    `similar` adds the generated examples most like it). `failed` items are names or (name, reason)."""
    spots = free_spots(observation)
    # `next_rung` (the default): the next task of the reference ladder for this very scene (free targets, correct
    # checks), so a small model that copies the example still proposes a sound, gradually harder task; past the
    # ladder a composite of its parts on this scene's free space (seeded: each ask and task differs). `fixed`:
    # always the same stack-two example, leaving the choice of task wholly to the model.
    suggested = (_next_example(observation, completed, failed, example_seed, min_difficulty)
                 if example_mode == "next_rung" and not request else None)
    problem_text = ""
    if problems:
        problem_text = ("## Problems with your last proposal\n"
                        f"Rejected: {prompts.one_line(previous, 700)}\n"
                        + "\n".join(f"- {p}" for p in problems) + "\nFix them and answer again.")
    if request:  # a person's request has its own template: no curriculum advice, an example of several objects
        return prompts.render(
            "request", objects=prompts.format_observation(observation, gripper=False),
            free_spots=", ".join(prompts.fmt_vec(s, 2) for s in spots) or "(none found)",
            workspace=f"x in [{WORKSPACE_X[0]}, {WORKSPACE_X[1]}], y in [{WORKSPACE_Y[0]}, {WORKSPACE_Y[1]}]",
            checks=ck.vocabulary_text(ck.request_vocabulary(observation)), request=prompts.one_line(request, 500),
            problems=problem_text,
            similar=examples_text(request, observation) if request_examples == "similar" else "",
            row_spacing=said_quantity(CONVENTIONS[("spacing", "d")], "m"),
            lift_height=said_quantity(CONVENTIONS[("lifted", "dz")], "m"))
    return prompts.render(
        "curriculum",
        objects=prompts.format_observation(observation, gripper=False),
        free_spots=", ".join(prompts.fmt_vec(s, 2) for s in spots) or "(none found)",
        workspace=f"x in [{WORKSPACE_X[0]}, {WORKSPACE_X[1]}], y in [{WORKSPACE_Y[0]}, {WORKSPACE_Y[1]}]",
        skills=prompts.format_skills(library, with_params=False, max_description=120),
        completed=_task_list(completed), failed=_task_list(failed),
        checks=ck.vocabulary_text(ck.prompt_vocabulary(observation)),
        example=json.dumps(suggested if suggested is not None else _fixed_example(observation)),
        example_note=("(a good next task for this scene: when unsure, answer with exactly this)"
                      if suggested is not None
                      else "(the format to follow; your task must be new: harder than the completed ones, "
                           "a structure that learned skills can build parts of)"),
        problems=problem_text)


# ----------------------------------------------------------------------------------- parse / validate

def _fmt(p: Sequence[float]) -> str:
    return prompts.fmt_vec(p)


def _now(objects: Mapping[str, Any], *names: str) -> str:
    """Where the objects of a conflict are now: a small model that put two objects at one spot (a swap, "next
    to") sees the measured positions it has to start from."""
    known = [n for n in names if n in objects]
    return (" (now " + ", ".join(f"{n} is at {_fmt(objects[n]['position'][:2])}" for n in known) + ")") if known else ""


def geometry_problems(checks: Sequence[Mapping[str, Any]], obs: Obs) -> list[str]:
    """Targets outside the workspace, below the table, in conflict, overlapping each other, the box or a
    cube that stays where it is."""
    objects = obs.get("objects") or {}
    problems: list[str] = []
    targets: dict[str, tuple[float, float, float | None]] = {}
    places = rest_places(checks)
    boxed = {o for o, p in places.items() if p.kind == "box"}
    off_table = boxed | {o for o, p in places.items() if p.kind == "on"}  # the target's height is not the table's
    for c in checks:
        point, moved_by = named_point(c), ck.moved_objects([c])  # the centre it writes out (x, y[, z])
        if point is None or len(moved_by) != 1:
            continue
        obj = moved_by[0]
        t = (point[0], point[1], point[2] if len(point) > 2 else None)
        if not (WORKSPACE_X[0] <= t[0] <= WORKSPACE_X[1] and WORKSPACE_Y[0] <= t[1] <= WORKSPACE_Y[1]):
            problems.append(f"target {_fmt(t[:2])} for {obj} is outside the workspace x in [{WORKSPACE_X[0]}, "
                            f"{WORKSPACE_X[1]}], y in [{WORKSPACE_Y[0]}, {WORKSPACE_Y[1]}]")
        if obj in targets:
            prev = targets[obj]
            if math.hypot(prev[0] - t[0], prev[1] - t[1]) > 2 * c.get("tol", ck.DEFAULT_TOL):
                problems.append(f"{obj} has two different targets, {_fmt(prev[:2])} and {_fmt(t[:2])}")
            if t[2] is None:
                continue
        targets[obj] = t
    moved = set(ck.moved_objects(checks))
    resting: dict[str, tuple[float, float, float]] = {}
    for obj, (x, y, z) in targets.items():
        if obj not in objects:
            continue
        on_table = resting_z(objects[obj])
        if z is not None and z < on_table - 0.005:
            problems.append(f"target height {z:.3f} for {obj} is below the table (resting on it means {on_table:.3f})")
        zz = z if z is not None else (None if obj in off_table else on_table)
        if zz is not None:
            resting[obj] = (x, y, zz)
    names = list(resting)
    for i, a in enumerate(names):
        ha, (wax, way) = float(objects[a]["size"][2]), ck.half_extents_xy(objects[a])
        ax, ay, az = resting[a]
        for b in names[i + 1:]:
            bx, by, bz = resting[b]
            hb, (wbx, wby) = float(objects[b]["size"][2]), ck.half_extents_xy(objects[b])
            if (abs(ax - bx) < wax + wbx - 0.002 and abs(ay - by) < way + wby - 0.002
                    and abs(az - bz) < (ha + hb) / 2 - 0.002):
                problems.append(f"targets of {a} {_fmt([ax, ay])} and {b} {_fmt([bx, by])} overlap "
                                f"({math.hypot(ax - bx, ay - by):.3f} m apart); leave at least "
                                f"{wax + wbx + 0.01:.2f} m between centres" + _now(objects, a, b))
        for other, o in objects.items():
            if other in moved or other == a:
                continue
            (ox, oy, oz), (wox, woy) = o["position"], ck.half_extents_xy(o)
            if abs(ax - ox) < wax + wox and abs(ay - oy) < way + woy and abs(az - oz) < (ha + float(o["size"][2])) / 2:
                problems.append(f"target {_fmt([ax, ay])} for {a} is occupied by {other} (at {_fmt([ox, oy])}), "
                                "which the task does not move")
        box = obs.get("box")
        if box and a not in boxed:
            bx_, by_ = box["position"][0], box["position"][1]
            hx, hy = box["size"][0] / 2 + BOX_WALL, box["size"][1] / 2 + BOX_WALL
            if abs(ax - bx_) < hx + wax and abs(ay - by_) < hy + way:
                problems.append(f"target {_fmt([ax, ay])} for {a} overlaps the box (x {bx_ - hx:.3f}..{bx_ + hx:.3f},"
                                f" y {by_ - hy:.3f}..{by_ + hy:.3f}); choose a free spot")
    for c in checks:
        pred = REGISTRY.get(str(c.get("check")))
        if pred is not None and pred.needs_box and not obs.get("box"):
            problems.append(f"{pred.name}({', '.join(pred.moved(c))}): this scene has no box")
        if pred is not None:
            problems.extend(pred.scene_problems(c, obs))
    problems.extend(_contradictions(checks))
    return problems


def _contradictions(checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """Checks no final state can pass together: an object resting on the table and also on another object,
    in the box or held up. A small model writes on_table for every object of a tower; the task could then
    never be verified, so it is refused with the pair named."""
    elsewhere = {o: p.said for o, p in rest_places(checks).items()}
    guarded = [t.rests_on_table for t in (parse_check(c)[0] for c in checks) if t is not None]  # a Check as it is
    return [f"on_table(obj={obj}) contradicts {elsewhere[obj]}: an object cannot rest on the table and there at "
            f"once; drop one of the two checks" for obj in guarded if obj is not None and obj in elsewhere]


def unsatisfiable(checks: Sequence[Any], observation: Obs) -> list[str]:
    """One problem naming the checks the goal solver proves cannot hold together in this scene, else [] (also
    for checks that do not validate: their problems are validation's). Every place a goal enters asks this (a
    proposal, a given task before its run, the lab's edit), so an impossible goal is refused before an attempt
    is spent on it. Each check is normalised here and none is dropped, so `checks[i]` is the writer's i. Said
    only where the geometry checks found nothing: they name a lone check's trouble in its own words (a target
    outside the workspace, no box) and keep the path they had, and a re-ask is not told one clash twice."""
    names = known_objects(observation)
    written = [ck.normalize_check(c, names) for c in checks]
    if any(ps for _, ps in written):
        return []
    normalised = [c for c, _ in written]
    if geometry_problems(normalised, observation):
        return []
    found = conflict(normalised, observation)
    return [found.text] if found else []


def validate_proposal(proposal: TaskProposal, observation: Obs, completed: Iterable[str] = (), *,
                      require_checks: bool = True, part: bool = False) -> list[str]:
    """Everything wrong with a proposal for this scene; normalises its checks in place when they are valid.
    `part`: the checks of one piece of a request (rvlab.agents.words), which may only keep objects or already
    hold: whether the whole moves something is judged once the pieces are joined."""
    problems: list[str] = []
    done = {str(c).lower() for c in completed}
    if proposal.name.lower() in done:
        problems.append(f"task {proposal.name!r} was already completed; propose a different task "
                        f"(completed: {', '.join(sorted(done))})")
    objects = known_objects(observation)
    if not proposal.checks:
        if require_checks:
            problems.append("'checks' is empty; give machine-checkable checks from the list (at least one)")
        return problems
    normalised, check_problems = ck.validate_checks(proposal.checks, objects)
    problems += check_problems
    if check_problems:
        return problems
    proposal.checks = normalised
    problems += geometry_problems(normalised, observation)
    if not problems:
        problems += unsatisfiable(normalised, observation)
    goals = [c for c in normalised if ck.PREDICATES[c["check"]].goal]
    if part:
        return problems
    if not goals:
        problems.append("the checks only guard (unchanged, on_table); add one that requires a change "
                        "(at, near_xy, on_top, in_box, stack, ...)")
    elif not problems and all(r.passed for r in ck.evaluate_all(normalised, observation, observation)):
        problems.append("all checks already pass in the current scene, so there is nothing to do; "
                        "propose a task that moves something")
    return problems


def parse_proposal(text: str, observation: Obs, completed: Iterable[str] = (), *, require_checks: bool = True,
                   source: str = "curriculum", selected: list[str] | None = None, request: str = "",
                   part: bool = False) -> tuple[TaskProposal | None, list[str]]:
    """An LLM reply -> (valid proposal, []) or (None, problems). Selectors in its checks (the request prompt
    offers them) are resolved on `observation` first; each one resolved is added to `selected`. With `request`
    (a person's words) the reply holds the checks alone (`REQUEST_SCHEMA`) and the task is the request's own
    (`user_proposal`): whatever else a reply holds is ignored."""
    try:
        data = prompts.extract_json(text, prefer_keys=("checks", "name"))
    except prompts.JSONExtractError as exc:
        return None, [str(exc) + "; answer with one JSON object only"]
    if isinstance(data, dict) and isinstance(data.get("checks"), list):
        checks, resolved, problems = selectors.resolve_checks(data["checks"], observation)
        if problems:
            return None, problems
        data = {**data, "checks": checks}
        if selected is not None:
            selected += [r.line() for r in resolved]
    if request:
        if not isinstance(data, dict) or not isinstance(data.get("checks"), list):
            return None, ["the reply must be a JSON object with the key checks, a list of check objects"]
        proposal, problems = user_proposal(request, data["checks"], completed), []
    else:
        proposal, problems = proposal_from_data(data, source)
    if proposal is None:
        return None, problems
    proposal.checks, proposal.repairs = repair_checks(proposal.checks)
    unsaid: list[str] = []
    if request:  # a figure the words do not give is the model's own: dropped, or asked again (goals.grounding)
        proposal.checks, dropped, unsaid = ground(proposal.checks, request, observation, free_spots(observation))
        proposal.repairs += dropped
    scene = _own_scene(proposal.checks, observation) if part else observation
    problems = validate_proposal(proposal, scene, completed, require_checks=require_checks, part=part)
    problems += unsaid
    return (None, problems) if problems else (proposal, [])


def _own_scene(checks: Sequence[Any], observation: Obs) -> dict[str, Any]:
    """The scene a part of a request is validated in: only the objects its checks name. Another part may move
    any other object ("put cube_a where cube_b is, then put cube_b in the box"), so none of them is an obstacle
    or kept here; the joined goal is validated in the whole scene."""
    named: set[str] = set()

    def walk(value: Any) -> None:
        if isinstance(value, str):
            named.add(value)
        elif isinstance(value, (list, tuple)):
            for v in value:
                walk(v)

    for c in checks:
        if isinstance(c, Mapping):
            for k, v in c.items():
                if k != "check":
                    walk(v)
    objects = observation.get("objects") or {}
    return {**observation, "objects": {n: o for n, o in objects.items() if n in named}}


# ---------------------------------------------------------------------------------------------- agent

NOVELTY_MAX_SIMILARITY = 0.9
"""A proposal whose description is this close (cosine similarity of all-MiniLM-L6-v2 embeddings) to a completed
task's is the same task under another name. Measured on the ladder's descriptions (tabletop, fixed layout vs
seed 3): the same rung re-targeted to other spots scores 0.93-1.00 against itself, two different rungs 0.37-0.83
(line vs sort by colour the highest), and the off-ladder suite's tasks at most 0.86 against any rung."""

Similar = Callable[[str], tuple[str, float]]
"""The completed task a description is most like, and how alike (cosine similarity); ("", 0.0) when none."""


def novelty_problems(proposal: TaskProposal, similar: Similar | None, min_difficulty: int) -> list[str]:
    """Why a proposal does not move the curriculum forward: it repeats a completed task by meaning (not by
    name), or it is easier than the hardest completed task (difficulty never goes back down)."""
    problems = []
    if proposal.difficulty < min_difficulty:
        problems.append(f"difficulty {proposal.difficulty} is below the hardest completed task ({min_difficulty}): "
                        "propose a harder task")
    if similar is not None:
        name, score = similar(proposal.description)
        if name and score >= NOVELTY_MAX_SIMILARITY:
            problems.append(f"the task is the completed task {name} again (description similarity {score:.2f}): "
                            "propose a new structure, not the same one elsewhere")
    return problems


class Curriculum:
    """Asks the LLM for the next task and re-asks (up to `max_asks` times) with the problems found."""

    def __init__(self, llm: LLMBackend, settings: Settings, max_asks: int = MAX_ASKS) -> None:
        self.llm, self.settings, self.max_asks = llm, settings, max_asks

    def propose(self, observation: Obs, library: Iterable[Any] = (), completed: Sequence[str] = (),
                failed: Sequence[Any] = (), *, request: str = "", on_token: TokenCallback | None = None,
                similar: Similar | None = None, min_difficulty: int = 0, fallback: bool = True,
                part: bool = False) -> ProposalResult:
        """`similar` and `min_difficulty` judge novelty (not for a person's request); `fallback=False` never
        takes the ladder's next task (past the ladder there is none to take); `part`: `request` is one piece of
        a person's request (rvlab.agents.words), validated as a part."""
        library = list(library)
        result = ProposalResult(None, [])
        problems: list[str] = []
        previous = ""
        for ask in range(self.max_asks):
            seed = 1000 * len(task_names(completed)) + 100 * len(task_names(failed)) + ask  # a new example each ask
            text = build_prompt(observation, library, completed, failed, problems=problems, previous=previous,
                                request=request, example_mode=self.settings.loop.curriculum_example,
                                example_seed=seed, min_difficulty=min_difficulty,
                                request_examples=self.settings.loop.request_examples)
            schema = (request_schema(observation) if request
                      else proposal_schema(observation, ck.prompt_vocabulary(observation)))
            call = prompts.ask(self.llm, self.settings, "words" if request else "curriculum", text, json_schema=schema,
                               on_token=on_token, retry=ask > 0)  # this scene's names and vocabulary
            result.calls.append(call)
            selected: list[str] = []
            proposal, problems = parse_proposal(call.response.text, observation, completed, selected=selected,
                                                require_checks=not request, source="user" if request else "curriculum",
                                                request=request, part=part)
            if proposal is not None and not request:
                problems = novelty_problems(proposal, similar, min_difficulty)
                proposal = None if problems else proposal
            if proposal is not None:
                result.proposal, result.problems, result.selected = proposal, [], selected
                return result
            result.rejected.append(problems)
            previous = call.response.text
        result.problems = problems
        if not request and fallback and self.settings.loop.curriculum_fallback == "ladder":
            # Every reply was invalid: take the ladder's next task for this scene, labelled as such.
            proposal = ladder_proposal(observation, completed, failed)
            if proposal is not None:
                result.proposal, result.fallback = proposal, True
        return result
