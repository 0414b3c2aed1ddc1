"""Static checks of a skill module before it ever runs: the skill contract (SKILL_METADATA, run(robot, ...) with
literal keyword defaults, a return value), the names it uses (objects of the scene, skills of the library and
their keywords), the sandbox policy's verdict, and what would make it run wrongly for this task (a names list
that moves the wrong object, a position literal where an object is now).

Why its own module: the planner asks for code and the lab's person edits it; both go through these checks, and
they are a job apart from building prompts. Every problem is worded to name the fix, because it goes back to the
model as the next attempt's feedback (`rvlab.agents.planner`).
"""

from __future__ import annotations

import ast
import difflib
import json
import re
from dataclasses import dataclass, field
from typing import Any, Collection, Iterable, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.agents.skill_cover import sequence_lists, sequence_params
from rvlab.goals import vocabulary as ck
from rvlab.goals.constraints import Constraint, FixedPoint
from rvlab.goals.geometry import CheckError
from rvlab.goals.predicates import REGISTRY, normalize
from rvlab.goals.predicates_relational import RelativePoint
from rvlab.skillcode import CodeUnparsable, Param, RunDef, SkillCode, parse_code

Obs = Mapping[str, Any]
OBJECT_CALLS = ("get_object_position", "get_object_pose")
OBJECT_KWARG_RE = re.compile(r"cube|obj|block|item|^name$")
"""Keyword names whose string values are meant as object names (cube_name, top_cube, objects, name)."""


@dataclass
class PlannedSkill:
    code: str
    name: str
    description: str
    problems: list[str]  # empty when the code may run
    params: dict[str, Any] = field(default_factory=dict)  # run()'s keyword parameters and defaults
    tags: list[str] = field(default_factory=list)
    calls: list[str] = field(default_factory=list)  # skills it calls through skills.call
    # The parse of `code` these checks read (None when it did not parse), so that later checks of the same code
    # (fixed_position_problems) need not parse it again; not part of to_dict.
    model: SkillCode | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "name": self.name, "description": self.description, "problems": self.problems,
                "params": self.params, "tags": self.tags, "calls": self.calls}


# ----------------------------------------------------------------------------------------- validation

def _sandbox_problems(code: SkillCode, known_objects: Collection[str] | None, known_skills: Collection[str] | None,
                      known_fixtures: Collection[str] = ()) -> list[Any]:
    """The sandbox's pass over the code (`rvlab.sandbox.validation.source_problems`: the policy, the skill
    contract, robot methods, literal object and skill names): it is the authority on what may run, and each
    problem it finds is said by it alone. Imported when first needed, since RestrictedPython is not light."""
    from rvlab.sandbox.validation import source_problems

    kwargs: dict[str, Any] = {}
    if known_objects is not None:
        kwargs["known_objects"] = list(known_objects)
    if known_skills is not None:
        kwargs["known_skills"] = list(known_skills)
    if known_fixtures:
        kwargs["known_fixtures"] = list(known_fixtures)
    return list(source_problems(code, **kwargs))


def _literal(node: ast.AST) -> Any:
    try:
        return ast.literal_eval(node)
    except (ValueError, SyntaxError, TypeError):
        return ast.unparse(node)


def _value(param: Param) -> Any:
    """A default as the prompt shows it: its value when it is a literal, else its source text."""
    return param.literal if param.is_literal else param.default_source


def _run_params(run: RunDef) -> tuple[dict[str, Any], list[str]]:
    """run()'s keyword parameters with their defaults, and the one rule of its signature the sandbox does not
    have (its first parameter is called `robot`: the prompts and the examples say `robot.`); a missing default,
    `*args` and `/` are the sandbox's to say."""
    problems: list[str] = []
    if run.positional and run.robot != "robot":
        problems.append(f"line {run.span.start}: run's first parameter must be `robot`: "
                        "def run(robot, name=default, ...)")
    params = {p.name: _value(p) for p in run.params if not p.required}
    return params, problems


def _metadata(model: SkillCode) -> tuple[dict[str, Any] | None, ast.AST | None]:
    """The SKILL_METADATA literal the store-time naming reads (the first), and its statement; whether it is
    complete is the sandbox's to say."""
    decl = model.metadata
    if decl is None:
        return None, None
    return decl.mapping, decl.node


def _object_problems(model: SkillCode, metadata_node: ast.AST | None, known_objects: Collection[str],
                     said: Collection[str] = ()) -> list[str]:
    """String literals that are meant as object names but are not in the scene (`said`: names the sandbox's pass
    already called unknown, which it alone reports)."""
    tree = model.tree
    known = [o for o in known_objects]
    allowed = ", ".join(known)
    skip: set[int] = set()
    if metadata_node is not None:
        skip.update(id(n) for n in ast.walk(metadata_node))
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            skip.update(id(n) for n in ast.walk(node))
    flagged: dict[str, int] = {}

    def flag(value: Any, line: int) -> None:
        if isinstance(value, str) and value not in known and value not in flagged:
            flagged[value] = line

    prefixes = {o.split("_")[0] + "_" for o in known if "_" in o}
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            s = node.value
            if s in known:
                continue
            if difflib.get_close_matches(s, known, n=1, cutoff=0.8) or any(
                    re.fullmatch(re.escape(p) + r"\d+", s) for p in prefixes):
                flag(s, node.lineno)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if node.func.attr in OBJECT_CALLS and node.args and isinstance(node.args[0], ast.Constant):
                flag(node.args[0].value, node.lineno)
            if node.func.attr == "call":
                for kw in node.keywords:
                    if kw.arg and OBJECT_KWARG_RE.search(kw.arg) and isinstance(kw.value, ast.Constant):
                        flag(kw.value.value, node.lineno)
    for run in model.runs:  # every plain `def run`, the robot's parameter included
        if run.is_async:
            continue
        for param in run.positional + run.keyword_only:
            if param.required or not OBJECT_KWARG_RE.search(param.name):
                continue
            value = _value(param)
            for item in value if isinstance(value, list) else [value]:
                if isinstance(item, str):
                    flag(item, run.span.start)
    return [f"line {line}: unknown object {value!r}; objects are {allowed}" for value, line in flagged.items()
            if value not in said]


def _skill_call_problems(model: SkillCode, known_skills: Collection[str] | None,
                         skill_params: Mapping[str, prompts.SkillInfo]) -> tuple[list[str], list[str]]:
    calls: list[str] = []
    problems: list[str] = []
    for call in model.calls:  # every skills.call("literal", ...), in ast.walk order
        name = call.target
        if name not in calls:
            calls.append(name)
        if known_skills is not None and name not in known_skills:
            continue  # the sandbox's pass names an unknown skill
        info = skill_params.get(name)
        if info is None or info.accepts_any_kwargs or not info.params:
            continue
        for keyword in call.keywords:
            if keyword is not None and keyword not in info.params:
                problems.append(f"line {call.line}: skills.call({name!r}) has no keyword {keyword!r}; it accepts "
                                f"{', '.join(info.params)}")
        if call.positional > 1:
            problems.append(f"line {call.line}: pass arguments to skills.call({name!r}) by keyword "
                            f"({', '.join(info.params)})")
    return calls, problems


def validate_skill(code: str | SkillCode, *, known_objects: Collection[str] | None = None,
                   known_skills: Collection[str] | None = None, skills: Iterable[Any] = (),
                   known_fixtures: Collection[str] = ()) -> PlannedSkill:
    """Check a skill module before it runs; every problem names the line and the fix.

    `code` is the source, or its SkillCode when the caller parsed it already (then it is not parsed again:
    this validation and the sandbox's read the one model). `skills` (SkillInfo-like) supply callee keyword
    arguments; `known_skills` defaults to their names.
    """
    parsed = code if isinstance(code, SkillCode) else None
    code = parsed.source if parsed is not None else code
    infos = {i.name: i for i in (prompts.SkillInfo.from_any(s) for s in skills)}
    if known_skills is None and infos:
        known_skills = list(infos)
    if not code.strip():
        return PlannedSkill(code, "", "", ["the reply contained no code"])
    try:
        model = parsed if parsed is not None else parse_code(code)
    except CodeUnparsable as unparsable:
        exc = unparsable.error
        if isinstance(exc, SyntaxError):
            line = (exc.text or "").strip()
            return PlannedSkill(code, "", "", [f"syntax error at line {exc.lineno}: {exc.msg}" +
                                               (f": {line}" if line else "")])
        return PlannedSkill(code, "", "", [f"the code does not parse: {exc}"])
    # The sandbox's pass first: the policy, SKILL_METADATA, run()'s signature, robot methods, literal object and
    # skill names. What follows adds only what it does not know: the library's keywords, the `robot` name, a
    # return value, object names meant but misspelt (every problem is said once, by the check that owns it).
    found = _sandbox_problems(model, known_objects, known_skills, known_fixtures)
    problems: list[str] = [p.text for p in found]
    said = {p.subject for p in found if p.kind == "object" and p.subject}
    metadata, metadata_node = _metadata(model)
    name = description = ""
    tags: list[str] = []
    if metadata is not None:
        name = metadata.get("name") if isinstance(metadata.get("name"), str) else ""
        description = metadata.get("description") if isinstance(metadata.get("description"), str) else ""
        raw_tags = metadata.get("tags")
        if isinstance(raw_tags, list) and all(isinstance(t, str) for t in raw_tags):
            tags = list(raw_tags)
    params: dict[str, Any] = {}
    if model.run is not None:
        params, run_problems = _run_params(model.run)
        problems += run_problems
        if not model.run.returns_value:
            problems.append("run never returns a value; return True when the task is verifiably done, else False")
    calls, call_problems = _skill_call_problems(model, known_skills, infos)
    problems += call_problems
    if known_objects is not None:
        problems += _object_problems(model, metadata_node, known_objects, said)
    return PlannedSkill(code=code, name=name, description=description, problems=_dedupe(problems), params=params,
                        tags=tags, calls=calls, model=model)


def _dedupe(items: Iterable[str]) -> list[str]:
    out: list[str] = []
    for item in items:
        if item not in out:
            out.append(item)
    return out


SAME_SPOT = 0.005
"""A literal this close (in x and y) to where an object is now names that spot, not a coincidence."""


def _point_literal(node: ast.AST) -> list[float] | None:
    if not isinstance(node, (ast.List, ast.Tuple)) or len(node.elts) not in (2, 3):
        return None
    values = [_literal(e) for e in node.elts]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return None
    return [float(v) for v in values]


def fixed_spots(checks: Sequence[Mapping[str, Any]], observation: Obs) -> list[tuple[float, float]]:
    """The (x, y) spots the task's own checks fix on the start layout: each predicate's declared point
    constraints (an `at`, a `near_xy`, the relational ones' points), as the solver reads them, instead of a
    list of predicates and argument names here. A check that does not validate fixes nothing."""
    spots: list[tuple[float, float]] = []
    for i, raw in enumerate(checks):
        check, problems = normalize(dict(raw))
        if problems:
            continue
        try:
            constraints = REGISTRY[check["check"]].constraints(check, observation, i)
        except (CheckError, KeyError):  # an object or the box the observation lacks: validation names it
            continue
        for c in constraints:
            spot = _start_spot(c, observation)
            if spot is not None:
                spots.append(spot)
    return spots


def _start_spot(constraint: Constraint, observation: Obs) -> tuple[float, float] | None:
    """Where a point constraint puts its object on the start layout, the one a skill could hard-code: a
    `FixedPoint` as it is, a `RelativePoint` from its references' start places; None for any other kind."""
    if isinstance(constraint, FixedPoint):
        return constraint.x, constraint.y
    if not isinstance(constraint, RelativePoint):
        return None
    objects = observation.get("objects") or {}
    if any(r not in objects for r in constraint.refs):
        return None
    x = sum(w * float(objects[r]["position"][0]) for r, w in zip(constraint.refs, constraint.weights))
    y = sum(w * float(objects[r]["position"][1]) for r, w in zip(constraint.refs, constraint.weights))
    return x + constraint.dx, y + constraint.dy


def fixed_position_problems(code: str | SkillCode, observation: Obs, checks: Sequence[Mapping[str, Any]]
                            ) -> list[str]:
    """An [x, y] or [x, y, z] literal in run()'s body at the spot where an object is now: the skill works on this
    layout only (rule 2). run()'s defaults and the task's own targets are exempt, since those are the task's
    numbers (a swap's targets are where the other cube is now).

    Seen with the 1.5B model: a stored stack skill called pick_and_place_cube with target_xy=[0.55, -0.1], where
    its bottom cube stood when it was learned; it passed there, failed every seeded layout, and every later task
    that called it stacked onto empty table.

    `code` is the source, or its SkillCode when the caller has parsed it already (`PlannedSkill.model`)."""
    if isinstance(code, SkillCode):
        model = code
    else:
        try:
            model = parse_code(code)
        except CodeUnparsable:
            return []
    run = model.run.node if model.run is not None else None
    if not isinstance(run, ast.FunctionDef):
        return []
    in_defaults = {id(n) for d in run.args.defaults + [d for d in run.args.kw_defaults if d is not None]
                   for n in ast.walk(d)}  # ast.walk yields each default itself too
    targets = fixed_spots(checks, observation)
    objects = observation.get("objects") or {}
    problems: list[str] = []
    for node in ast.walk(run):
        if id(node) in in_defaults:
            continue
        point = _point_literal(node)
        if point is None or any(abs(point[0] - t[0]) < SAME_SPOT and abs(point[1] - t[1]) < SAME_SPOT for t in targets):
            continue
        for name, obj in objects.items():
            x, y = obj["position"][0], obj["position"][1]
            if abs(point[0] - x) < SAME_SPOT and abs(point[1] - y) < SAME_SPOT:
                problems.append(f"line {node.lineno}: {prompts.literal(point)} is where {name} is now: read it at "
                                f"run time with robot.get_object_position(\"{name}\"), so the skill works wherever "
                                f"{name} is")
                break
    return problems


def mover_problems(params: Mapping[str, Any], checks: Sequence[Mapping[str, Any]],
                   order: Sequence[str] = ()) -> list[str]:
    """A run() whose keyword parameters are a list of names and a list of targets moves every name in its
    default list. When that list holds an object the task does not move and leaves out one it must, the skill
    would run wrongly, so the attempt is refused before it runs, naming both.

    Seen with the 1.5B model: it took the targets from the task but the names from the example's defaults,
    moved a cube the task keeps in place and left the task's own cube where it was, three attempts running,
    while the feedback listed only the failed checks; told to take the names from the sub-goals, it kept them
    three attempts more, so the refusal quotes the sub-goals' objects as a literal to copy."""
    seq = sequence_params(prompts.SkillInfo("run", params=dict(params)))
    moved = ck.moving_objects(checks)
    if seq is None or not moved:
        return []
    names_kw, _, names, _ = seq
    kept = [n for n in names if n not in moved]
    missing = [m for m in moved if m not in names]
    if not kept or not missing:
        return []
    fix = (f"use {names_kw}={json.dumps(list(order))}, the sub-goals' objects in their order" if order else
           f"take {names_kw} from the task's sub-goals (their run() keyword parameters)")
    return [f"run()'s default {names_kw} names {', '.join(kept)}, which this task does not move, and leaves out "
            f"{', '.join(missing)}, which it must move: {fix}"]


def pairing_problems(params: Mapping[str, Any], targets: Sequence[Sequence[float]] = ()) -> list[str]:
    """A run() whose defaults are one list of object names and one list of targets pairs them by position, so
    lists of different lengths leave objects without a target (zip stops at the shorter): the skill would run
    wrongly, so the attempt is refused before it runs, quoting the sub-goals' targets to copy when given.

    Seen with the 1.5B model: it took two [x, y] spots from the task's description for three cubes, one of
    them to be set on another, so the third cube never moved and the second stayed on the table."""
    found = sequence_lists(params)
    if found is None or len(found[0][1]) == len(found[1][1]):
        return []
    (names_kw, name_list), (targets_kw, target_list) = found
    fix = (f"use {targets_kw}={json.dumps([list(t) for t in targets])}, the sub-goals' target centres in their "
           f"order" if len(targets) == len(name_list) else "give each name its own target, in the same order")
    return [f"run()'s default {targets_kw} has {len(target_list)} entries for the {len(name_list)} names in "
            f"{names_kw}, so {', '.join(name_list[len(target_list):]) or 'a target'} would get "
            f"{'no target' if len(target_list) < len(name_list) else 'a target meant for no object'}: {fix}"]
