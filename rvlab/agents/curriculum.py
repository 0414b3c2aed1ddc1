"""The curriculum agent: proposes the next task as JSON, validated before anything runs.

Why validation matters here: a small model invents object names, puts targets outside the reachable
workspace or on top of each other, and re-proposes what it already did. Each of those is caught from the
proposal and the current observation alone, and the model is re-asked with the problems spelled out
(which is cheaper than a failed execution). A person can also type a task (`proposal_from_user_text`);
common phrasings become machine-checkable checks without an LLM.

API: `Curriculum(llm, settings).propose(observation, library, completed, failed) -> ProposalResult`,
`parse_proposal`, `validate_proposal`, `PROPOSAL_SCHEMA`, `free_spots`, `find_layout`.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.agents.repair import repair_checks
from rvlab.agents import prompts
from rvlab.agents.llm.base import LLMBackend, TokenCallback
from rvlab.config import Settings

Obs = Mapping[str, Any]

WORKSPACE_X = (0.3, 0.7)
WORKSPACE_Y = (-0.4, 0.4)
TABLE_Z = 0.0
FINGER_CLEARANCE = (0.03, 0.05)
"""Free space (x, y) kept between a target's footprint and any other object's, for the open fingers: they
open to 8 cm across a 5 cm cube along world y when an object is set down at yaw 0 (the seed skill's
default), so a neighbour along y needs more room than one along x (measured: 3 cm along y pushed it)."""
BOX_WALL = 0.01
"""Assumed box wall thickness: the observation gives the inner size only."""
MAX_ASKS = 3
NAME_RE = re.compile(r"^[a-z][a-z0-9_]{2,59}$")


class CurriculumError(RuntimeError):
    """No valid proposal after re-asking; carries the last problems."""


@dataclass
class TaskProposal:
    name: str
    description: str
    success_criteria: str
    checks: list[dict[str, Any]]
    difficulty: int
    required_skills: list[str] = field(default_factory=list)
    source: str = "curriculum"  # curriculum | user | suite | ladder (fallback when every LLM reply was invalid)
    checks_origin: str = ""  # given tasks: given | phrase_rules | llm | none (rvlab.tasks.given)
    repairs: list[str] = field(default_factory=list)  # mends made to an LLM's checks (rvlab.agents.repair)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "TaskProposal":
        return cls(name=str(data["name"]), description=str(data.get("description", "")),
                   success_criteria=str(data.get("success_criteria", "")), checks=list(data.get("checks", [])),
                   difficulty=int(data.get("difficulty", 1)), required_skills=list(data.get("required_skills", [])),
                   source=str(data.get("source", "curriculum")), checks_origin=str(data.get("checks_origin", "")),
                   repairs=[str(r) for r in data.get("repairs", [])])

    def to_prompt_text(self) -> str:
        """The task as every other prompt shows it; `Checks:` is one JSON line (read back by `task_from_text`)."""
        return (f"Task: {self.name} (difficulty {self.difficulty})\n"
                f"Description: {prompts.one_line(self.description)}\n"
                f"Success when: {prompts.one_line(self.success_criteria) or 'all checks pass'}\n"
                f"Checks: {json.dumps(self.checks, separators=(', ', ': '))}")


def task_from_text(text: str) -> TaskProposal | None:
    """Read `TaskProposal.to_prompt_text` back out of a prompt (the scripted backend does this)."""
    name = re.search(r"^Task: ([a-z][a-z0-9_]*) \(difficulty (\d+)\)", text, re.M)
    if not name:
        return None
    desc = re.search(r"^Description: (.*)$", text, re.M)
    crit = re.search(r"^Success when: (.*)$", text, re.M)
    checks_line = re.search(r"^Checks: (.*)$", text, re.M)
    try:
        checks = json.loads(checks_line.group(1)) if checks_line else []
    except json.JSONDecodeError:
        checks = []
    return TaskProposal(name=name.group(1), description=desc.group(1) if desc else "",
                        success_criteria=crit.group(1) if crit else "", checks=checks if isinstance(checks, list) else [],
                        difficulty=int(name.group(2)))


# ---------------------------------------------------------------------------------------- JSON schema

PROPOSAL_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "name": {"type": "string"},
        "description": {"type": "string"},
        "success_criteria": {"type": "string"},
        "checks": {"type": "array", "items": ck.CHECK_SCHEMA, "minItems": 1},
        "difficulty": {"type": "integer", "minimum": 1, "maximum": 10},
        "required_skills": {"type": "array", "items": {"type": "string"}},
    },
    "required": ["name", "description", "success_criteria", "checks", "difficulty", "required_skills"],
    "additionalProperties": False,
}
"""For Ollama's `format` (structured output): the model can then only emit a proposal of this shape."""


# --------------------------------------------------------------------------------------------- layout

@dataclass(frozen=True)
class _Rect:
    x: float
    y: float
    hx: float
    hy: float
    label: str


def _obstacles(obs: Obs, exclude: Iterable[str] = ()) -> list[_Rect]:
    skip = set(exclude)
    rects = [_Rect(o["position"][0], o["position"][1], *ck.half_extents_xy(o), name)
             for name, o in (obs.get("objects") or {}).items() if name not in skip]
    box = obs.get("box")
    if box:
        rects.append(_Rect(box["position"][0], box["position"][1], box["size"][0] / 2 + BOX_WALL,
                           box["size"][1] / 2 + BOX_WALL, "box"))
    return rects


def _clear(x: float, y: float, half: float, rects: Sequence[_Rect],
           clearance: tuple[float, float] = FINGER_CLEARANCE) -> bool:
    return all(abs(x - r.x) >= r.hx + half + clearance[0] or abs(y - r.y) >= r.hy + half + clearance[1]
               for r in rects)


def _anchors(pref: tuple[float, float], margin: float) -> list[tuple[float, float]]:
    xs = [round(WORKSPACE_X[0] + margin + 0.01 * i, 3)
          for i in range(int(round((WORKSPACE_X[1] - WORKSPACE_X[0] - 2 * margin) / 0.01)) + 1)]
    ys = [round(WORKSPACE_Y[0] + margin + 0.01 * i, 3)
          for i in range(int(round((WORKSPACE_Y[1] - WORKSPACE_Y[0] - 2 * margin) / 0.01)) + 1)]
    grid = [(x, y) for x in xs for y in ys]
    grid.sort(key=lambda p: (round(math.hypot(p[0] - pref[0], p[1] - pref[1]), 4), p[0], p[1]))
    return grid


def _inside(x: float, y: float, margin: float) -> bool:
    return (WORKSPACE_X[0] + margin - 1e-9 <= x <= WORKSPACE_X[1] - margin + 1e-9
            and WORKSPACE_Y[0] + margin - 1e-9 <= y <= WORKSPACE_Y[1] - margin + 1e-9)


def find_layout(obs: Obs, offsets: Sequence[tuple[float, float]] | Callable[[str], Sequence[tuple[float, float]]], *,
                axes: Sequence[str] = ("x", "y"), half: float = 0.025, pref: tuple[float, float] = (0.5, 0.0),
                margin: float = 0.04) -> tuple[list[list[float]], str] | None:
    """Free table positions for a formation: `offsets` (du, dv) relative to an anchor, u along `axis`
    (or a function of the axis giving them, when spacing differs by direction).

    Every target keeps finger clearance from every object's current footprint (moved ones included, since
    they are still there while the first cubes are placed) and from the box. The formation's centroid is
    kept as close to `pref` (the middle of the workspace) as possible. Deterministic. None if it fits nowhere.
    """
    rects = _obstacles(obs)
    best: tuple[float, list[list[float]], str] | None = None
    for axis in axes:
        offs = list(offsets(axis) if callable(offsets) else offsets)
        cu = sum(o[0] for o in offs) / len(offs)
        cv = sum(o[1] for o in offs) / len(offs)
        for ax, ay in _anchors((pref[0], pref[1]), margin):
            if axis == "x":
                pts = [[round(ax + du - cu, 4) + 0.0, round(ay + dv - cv, 4) + 0.0] for du, dv in offs]
            else:
                pts = [[round(ax + dv - cv, 4) + 0.0, round(ay + du - cu, 4) + 0.0] for du, dv in offs]
            if all(_inside(p[0], p[1], margin) and _clear(p[0], p[1], half, rects) for p in pts):
                score = math.hypot(ax - pref[0], ay - pref[1])
                if best is None or score < best[0] - 1e-9:
                    best = (score, pts, axis)
                break
    return (best[1], best[2]) if best else None


def free_spots(obs: Obs, n: int = 4, half: float = 0.025, spread: float = 0.1) -> list[list[float]]:
    """Up to n free table spots for a cube, `spread` apart, nearest the workspace centre first."""
    rects = _obstacles(obs)
    spots: list[list[float]] = []
    for x, y in _anchors((0.5, 0.0), 0.04):
        if _clear(x, y, half, rects) and all(math.hypot(x - s[0], y - s[1]) >= spread for s in spots):
            spots.append([x, y])
            if len(spots) == n:
                break
    return spots


# ------------------------------------------------------------------------------------------- prompt

def task_names(items: Iterable[Any]) -> list[str]:
    """Task names from what the loop keeps: names, (name, reason) pairs or {"name": ...} records; in order,
    repeats kept (a task that failed twice counts twice)."""
    return [str(i[0]) if isinstance(i, (tuple, list)) else str(i.get("name")) if isinstance(i, Mapping) else str(i)
            for i in items]


def ladder_proposal(obs: Obs, completed: Iterable[Any] = (), failed: Iterable[Any] = ()) -> "TaskProposal | None":
    """The ladder's next task for this scene as a proposal labelled `source: ladder` (None: nothing left)."""
    from rvlab.agents.ladder import next_rung

    rung = next_rung(obs, task_names(completed), task_names(failed))
    return proposal_from_data(rung, source="ladder")[0] if rung is not None else None


def ladder_done(obs: Obs, completed: Iterable[Any] = (), failed: Iterable[Any] = ()) -> bool:
    """True when the ladder has no task left for this scene (every rung completed or retried)."""
    return ladder_proposal(obs, completed, failed) is None


def _next_example(obs: Obs, completed: Iterable[Any] = (), failed: Iterable[Any] = (), seed: int = 0,
                  min_difficulty: int = 0) -> dict[str, Any] | None:
    """The ladder's next task for this scene, else (past the ladder) a new composite of the parts the ladder
    taught (`rvlab.agents.structures`); None when neither fits."""
    from rvlab.agents.ladder import next_rung
    from rvlab.agents.structures import composite_proposal

    proposal = next_rung(obs, task_names(completed), task_names(failed))
    return proposal if proposal is not None else composite_proposal(obs, seed, min_difficulty)


def _example(obs: Obs, completed: Iterable[Any] = (), failed: Iterable[Any] = (), mode: str = "next_rung",
             seed: int = 0, min_difficulty: int = 0) -> str:
    """The prompt's example answer, with real object names so a small model never needs to invent any.

    `next_rung` (the default): the next task of the reference ladder for this very scene (free targets,
    correct checks), so a small model that copies the example still proposes a sound, gradually harder task;
    past the ladder a composite of its parts on this scene's free space (seeded: each ask and task differs);
    `fixed`: always the same stack-two example, leaving the choice of task wholly to the model.
    """
    if mode == "next_rung":
        proposal = _next_example(obs, completed, failed, seed, min_difficulty)
        if proposal is not None:
            return json.dumps(proposal)
    names = [n for n, o in (obs.get("objects") or {}).items() if o.get("shape", "box") == "box"] or \
        list(obs.get("objects") or {}) or ["cube_a", "cube_b"]
    a, b = names[0], names[1 % len(names)]
    example = {"name": "stack_two_cubes", "description": f"Put {a} on top of {b}.",
               "success_criteria": f"{a} rests centred on {b}; nothing else moves.",
               "checks": [{"check": "on_top", "a": a, "b": b, "tol": 0.01},
                          {"check": "unchanged", "except": [a], "tol": 0.01}],
               "difficulty": 3, "required_skills": ["pick_and_place_cube"]}
    return json.dumps(example)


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
                 min_difficulty: int = 0) -> str:
    """Render `prompts/curriculum.txt`, or `prompts/request.txt` for a person's request. `failed` items are names
    or (name, reason)."""
    spots = free_spots(observation)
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
            checks=ck.vocabulary_text(), request=prompts.one_line(request, 500), problems=problem_text)
    return prompts.render(
        "curriculum",
        objects=prompts.format_observation(observation, gripper=False),
        free_spots=", ".join(prompts.fmt_vec(s, 2) for s in spots) or "(none found)",
        workspace=f"x in [{WORKSPACE_X[0]}, {WORKSPACE_X[1]}], y in [{WORKSPACE_Y[0]}, {WORKSPACE_Y[1]}]",
        skills=prompts.format_skills(library, with_params=False, max_description=120),
        completed=_task_list(completed), failed=_task_list(failed), checks=ck.vocabulary_text(),
        example=_example(observation, completed, failed, example_mode, example_seed, min_difficulty),
        example_note=("(a good next task for this scene: when unsure, answer with exactly this)"
                      if example_mode == "next_rung" and
                      _next_example(observation, completed, failed, example_seed, min_difficulty) is not None
                      else "(the format to follow; your task must be new: harder than the completed ones, "
                           "a structure that learned skills can build parts of)"),
        problems=problem_text)


# ----------------------------------------------------------------------------------- parse / validate

def _slug(text: str) -> str:
    return re.sub(r"_+", "_", re.sub(r"[^a-z0-9]+", "_", str(text).strip().lower())).strip("_")


def _coerce_int(value: Any) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, str) and value.strip().isdigit():
        return int(value.strip())
    return None


def proposal_from_data(data: Mapping[str, Any], source: str = "curriculum") -> tuple[TaskProposal | None, list[str]]:
    """Coerce a parsed JSON object into a TaskProposal, leniently where the meaning is unambiguous."""
    problems: list[str] = []
    raw_name = data.get("name")
    if not isinstance(raw_name, str) or not raw_name.strip():
        problems.append("'name' must be a short snake_case string, e.g. \"stack_two_cubes\"")
        name = ""
    else:
        name = _slug(raw_name)
        if not NAME_RE.match(name):
            problems.append(f"'name' {prompts.one_line(raw_name, 80)!r} must be snake_case letters, digits and _, "
                            "3-60 characters, starting with a letter")
    description = data.get("description")
    if not isinstance(description, str) or not description.strip():
        problems.append("'description' must be a non-empty string saying what to do, with real object names")
        description = ""
    criteria = data.get("success_criteria", "")
    if isinstance(criteria, list):
        criteria = "; ".join(str(c) for c in criteria)
    if not isinstance(criteria, str):
        problems.append("'success_criteria' must be a string")
        criteria = ""
    difficulty = _coerce_int(data.get("difficulty", 1))
    if difficulty is None or not 1 <= difficulty <= 10:
        problems.append(f"'difficulty' must be an integer from 1 to 10, got {data.get('difficulty')!r}")
        difficulty = 1
    skills = data.get("required_skills", [])
    if isinstance(skills, str):
        skills = [s.strip() for s in skills.split(",") if s.strip()]
    if not isinstance(skills, list) or not all(isinstance(s, str) for s in skills):
        problems.append("'required_skills' must be a list of skill names")
        skills = []
    checks = data.get("checks", [])
    if not isinstance(checks, list):
        problems.append(f"'checks' must be a list of check objects, got {type(checks).__name__}")
        checks = []
    proposal = TaskProposal(name=name, description=prompts.one_line(description, 400),
                            success_criteria=prompts.one_line(criteria, 400), checks=checks, difficulty=difficulty,
                            required_skills=[str(s) for s in skills], source=source)
    return (None if problems else proposal), problems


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
    supported: set[str] = set()
    boxed: set[str] = set()
    for c in checks:
        kind = c.get("check")
        if kind == "on_top":
            supported.add(c["a"])
        elif kind == "stack":
            supported.update(c["objs"][1:])
        elif kind == "in_box":
            boxed.add(c["obj"])
        if kind not in ("at", "near_xy"):
            continue
        obj = c["obj"]
        t = (c["xyz"][0], c["xyz"][1], c["xyz"][2]) if kind == "at" else (c["xy"][0], c["xy"][1], None)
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
        h = float(objects[obj]["size"][2])
        if z is not None and z < h / 2 - 0.005:
            problems.append(f"target height {z:.3f} for {obj} is below the table (resting on it means {h / 2:.3f})")
        zz = z if z is not None else (None if obj in supported or obj in boxed else h / 2)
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
        if c.get("check") == "in_box" and not obs.get("box"):
            problems.append(f"in_box({c['obj']}): this scene has no box")
    problems.extend(_contradictions(checks))
    return problems


def _contradictions(checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """Checks no final state can pass together: an object resting on the table and also on another object,
    in the box or held up. A small model writes on_table for every object of a tower; the task could then
    never be verified, so it is refused with the pair named."""
    elsewhere: dict[str, str] = {}
    for c in checks:
        kind = c.get("check")
        if kind == "on_top":
            elsewhere.setdefault(str(c.get("a")), f"on_top(a={c.get('a')}, b={c.get('b')})")
        elif kind == "stack":
            for name in list(c.get("objs") or [])[1:]:
                elsewhere.setdefault(str(name), f"stack(objs=[{', '.join(map(str, c.get('objs') or []))}])")
        elif kind in ("in_box", "lifted"):
            elsewhere.setdefault(str(c.get("obj")), f"{kind}(obj={c.get('obj')})")
    return [f"on_table(obj={c.get('obj')}) contradicts {elsewhere[str(c.get('obj'))]}: an object cannot rest on "
            f"the table and there at once; drop one of the two checks"
            for c in checks if c.get("check") == "on_table" and str(c.get("obj")) in elsewhere]


def validate_proposal(proposal: TaskProposal, observation: Obs, completed: Iterable[str] = (), *,
                      require_checks: bool = True) -> list[str]:
    """Everything wrong with a proposal for this scene; normalises its checks in place when they are valid."""
    problems: list[str] = []
    done = {str(c).lower() for c in completed}
    if proposal.name.lower() in done:
        problems.append(f"task {proposal.name!r} was already completed; propose a different task "
                        f"(completed: {', '.join(sorted(done))})")
    objects = prompts.known_objects(observation)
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
    goals = [c for c in normalised if ck.PREDICATES[c["check"]].goal]
    if not goals:
        problems.append("the checks only guard (unchanged, on_table); add one that requires a change "
                        "(at, near_xy, on_top, in_box, stack, ...)")
    elif not problems and all(r.passed for r in ck.evaluate_all(normalised, observation, observation)):
        problems.append("all checks already pass in the current scene, so there is nothing to do; "
                        "propose a task that moves something")
    return problems


def parse_proposal(text: str, observation: Obs, completed: Iterable[str] = (), *, require_checks: bool = True,
                   source: str = "curriculum") -> tuple[TaskProposal | None, list[str]]:
    """An LLM reply -> (valid proposal, []) or (None, problems)."""
    try:
        data = prompts.extract_json(text, prefer_keys=("checks", "name"))
    except prompts.JSONExtractError as exc:
        return None, [str(exc) + "; answer with one JSON object only"]
    proposal, problems = proposal_from_data(data, source)
    if proposal is None:
        return None, problems
    proposal.checks, proposal.repairs = repair_checks(proposal.checks)
    problems = validate_proposal(proposal, observation, completed, require_checks=require_checks)
    return (None, problems) if problems else (proposal, [])


# ---------------------------------------------------------------------------------------------- agent

@dataclass
class ProposalResult:
    proposal: TaskProposal | None
    problems: list[str]  # of the last reply when no proposal was accepted
    calls: list[prompts.LLMCall] = field(default_factory=list)
    rejected: list[list[str]] = field(default_factory=list)  # problems of each rejected reply, in order
    fallback: bool = False  # every reply was invalid and the ladder's next task was taken instead

    @property
    def ok(self) -> bool:
        return self.proposal is not None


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
                ) -> ProposalResult:
        """`similar` and `min_difficulty` judge novelty (not for a person's request); `fallback=False` never
        takes the ladder's next task (past the ladder there is none to take)."""
        library = list(library)
        result = ProposalResult(None, [])
        problems: list[str] = []
        previous = ""
        for ask in range(self.max_asks):
            seed = 1000 * len(task_names(completed)) + 100 * len(task_names(failed)) + ask  # a new example each ask
            text = build_prompt(observation, library, completed, failed, problems=problems, previous=previous,
                                request=request, example_mode=self.settings.loop.curriculum_example,
                                example_seed=seed, min_difficulty=min_difficulty)
            call = prompts.ask(self.llm, self.settings, "curriculum", text, json_schema=PROPOSAL_SCHEMA,
                               on_token=on_token)
            result.calls.append(call)
            proposal, problems = parse_proposal(call.response.text, observation, completed,
                                                require_checks=not request, source="user" if request else "curriculum")
            if proposal is not None and not request:
                problems = novelty_problems(proposal, similar, min_difficulty)
                proposal = None if problems else proposal
            if proposal is not None:
                result.proposal, result.problems = proposal, []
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


# ------------------------------------------------------------------------------------- typed requests

def resolve_object(phrase: str, obs: Obs) -> str | None:
    """'cube_red', 'the red cube', 'red' -> an object name, when exactly one object matches."""
    objects = obs.get("objects") or {}
    text = phrase.strip().lower()
    for name in objects:
        if re.search(rf"\b{re.escape(name.lower())}\b", text):
            return name
    words = set(re.findall(r"[a-z]+", text))
    matches = [n for n, o in objects.items() if str(o.get("color", "")).lower() in words]
    if any(w in words for w in ("cube", "block")):
        matches = [n for n in matches if objects[n].get("shape", "box") == "box"] or matches
    if "cylinder" in words:
        matches = [n for n in matches if objects[n].get("shape") == "cylinder"] or matches
    return matches[0] if len(matches) == 1 else None


_REQUEST_RULES = (
    ("on_top", re.compile(r"\b(?:stack|put|place|set)\s+(?P<a>.+?)\s+(?:on top of|onto|on)\s+(?P<b>.+)$")),
    ("in_box", re.compile(r"\b(?:put|place|drop|move|set)\s+(?P<a>.+?)\s+(?:into|inside|in)\s+(?:the\s+)?box\b")),
    ("near_xy", re.compile(rf"\b(?:move|put|place|set)\s+(?P<a>.+?)\s+(?:to|at)\s+\(?\s*(?P<x>-?\d+(?:\.\d+)?)\s*,\s*"
                           rf"(?P<y>-?\d+(?:\.\d+)?)")),
    ("lifted", re.compile(r"\b(?:lift|raise|pick up)\s+(?P<a>.+?)(?:\s+(?:by\s+)?(?P<dz>\d+(?:\.\d+)?)\s*"
                          r"(?P<unit>cm|mm|m|metres?|meters?|centimetres?|centimeters?)?\b.*)?\s*$")),
)


def _length(number: str, unit: str | None) -> float:
    """A length a person typed, in metres: '10' 'cm' -> 0.1; a bare number is metres."""
    unit = (unit or "m").lower()
    scale = 0.001 if unit == "mm" else 0.01 if unit.startswith("c") else 1.0
    return round(float(number) * scale, 4)


def checks_from_request(text: str, obs: Obs) -> list[dict[str, Any]] | None:
    """Checks for the phrasings a person most often types; None when the request is not one of them."""
    lowered = " ".join(text.lower().split()).rstrip(".!")
    for kind, pattern in _REQUEST_RULES:
        m = pattern.search(lowered)
        if not m:
            continue
        if re.search(r"\b(?:and|both|all)\b|,", m["a"]):
            continue  # several objects: one rule would narrow the task to the first (the LLM reads lists)
        a = resolve_object(m["a"], obs)
        if a is None:
            continue
        if kind == "on_top":
            b = resolve_object(m["b"], obs)
            if b is None or b == a:
                continue
            checks: list[dict[str, Any]] = [{"check": "on_top", "a": a, "b": b, "tol": ck.DEFAULT_TOL}]
        elif kind == "in_box":
            checks = [{"check": "in_box", "obj": a, "tol": ck.DEFAULT_TOL}]
        elif kind == "near_xy":
            checks = [{"check": "near_xy", "obj": a, "xy": [float(m["x"]), float(m["y"])], "tol": ck.DEFAULT_TOL},
                      {"check": "on_table", "obj": a, "tol": ck.DEFAULT_TOL}]
        else:
            checks = [{"check": "lifted", "obj": a, "dz": _length(m["dz"], m["unit"]) if m["dz"] else 0.05}]
        if len(obs.get("objects") or {}) > 1 and kind != "lifted":
            checks.append({"check": "unchanged", "except": [a], "tol": ck.DEFAULT_TOL})
        return checks
    return None


def user_task_name(text: str, completed: Iterable[str]) -> str:
    """`user_<first words>` for a typed task, numbered when that name was already completed."""
    words = [w for w in _slug(text).split("_") if w and w not in ("the", "a", "an", "please")][:5]
    base = ("user_" + "_".join(words))[:50].rstrip("_") if words else "user_task"
    done = {c.lower() for c in completed}
    name, n = base, 2
    while name in done:
        name, n = f"{base}_{n}", n + 1
    return name


def proposal_from_user_text(text: str, observation: Obs, completed: Sequence[str] = (), *,
                            llm: LLMBackend | None = None, settings: Settings | None = None,
                            library: Iterable[Any] = (), on_token: TokenCallback | None = None) -> ProposalResult:
    """A task a person typed: JSON is parsed as a proposal; common phrasings ("stack the red cube on the
    green one", "put cube_blue in the box", "move cube_red to 0.5, 0.1") get checks without an LLM;
    anything else goes to the curriculum LLM when one is given, else becomes a task without checks
    (judged by the LLM critic alone, which the verdict records)."""
    stripped = text.strip()
    if stripped.startswith("{"):
        proposal, problems = parse_proposal(stripped, observation, completed, require_checks=False, source="user")
        return ProposalResult(proposal, problems)
    if not stripped:
        return ProposalResult(None, ["the task text is empty"])
    checks = checks_from_request(stripped, observation)
    if checks is not None:
        proposal = TaskProposal(name=user_task_name(stripped, completed), description=prompts.one_line(stripped, 400),
                                success_criteria=prompts.one_line(stripped, 400), checks=checks,
                                difficulty=min(10, 1 + len(ck.moved_objects(checks))), source="user")
        problems = validate_proposal(proposal, observation, completed)
        if not problems or llm is None or settings is None:
            return ProposalResult(None if problems else proposal, problems)
        # the rule's checks do not fit this scene: the LLM reads the request as a whole (as rvlab.tasks.given does)
    if llm is not None and settings is not None:
        return Curriculum(llm, settings).propose(observation, library, completed, (), request=stripped,
                                                 on_token=on_token)
    proposal = TaskProposal(name=user_task_name(stripped, completed), description=prompts.one_line(stripped, 400),
                            success_criteria=prompts.one_line(stripped, 400), checks=[], difficulty=3, source="user")
    return ProposalResult(proposal, [])
