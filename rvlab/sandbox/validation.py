"""Static validation of a skill before anything runs: the problems a planner (or a person) can fix in the code.

Separate from `policy.py` because the two have different readers. The policy (compile rules, step
instrumentation, run()'s keywords) is what the sandbox worker imports on every start and applies on every
`skills.call`; this module is only for the parent process, where the planner, the lab's code review and the
library (`skills add`, imports, verification) ask "would this code be accepted, and if not, what is wrong?"
before spending a sandboxed run on it. It reads the code through `rvlab.skillcode` (the one model of a skill's
code) and adds what only a validation knows: the scene's objects, the robot's methods, the library's skills and
their keywords.

Problems are sentences for a small model: each names the line and the fix. Their order is the order of the
checks below (compile, SKILL_METADATA, run(), then robot and skills calls in `ast.walk` order), and the planner
feeds them back verbatim, so recorded prompts depend on both.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from rvlab.sandbox.policy import PolicyError, compile_skill
from rvlab.skillcode import (SKILL_NAME_RULE, CodeUnparsable, MetadataDecl, RunDef, SkillCode, code_of,
                             valid_skill_name)

# The robot methods as documented in docs/ARCHITECTURE.md. At run time the runner sends the real
# `RobotAPI.METHODS`; this copy is only the default for static validation without the simulator.
DEFAULT_ROBOT_METHODS = (
    "move_ee", "open_gripper", "close_gripper", "wait", "get_object_position", "get_object_pose",
    "list_objects", "get_ee_position", "get_gripper_width", "get_box_position", "get_observation", "log",
)
# `RobotAPI.FIXTURE_METHODS`: offered only in a scene with a drawer, a lidded box or an object too wide to grasp.
# Accepted by default validation (which knows no scene) but not listed in its message, whose text stays as it was.
FIXTURE_ROBOT_METHODS = ("move_ee_linear", "get_handle_pose", "get_joint_state", "list_fixtures")
OBJECT_NAME_METHODS = ("get_object_position", "get_object_pose")
SKILLS_METHODS = ("list", "has", "call")

KwargsLookup = Callable[[str], "Mapping[str, str] | None"]


@dataclass(frozen=True)
class SourceProblem:
    """One problem of a skill's source, found by the one pass that owns it (`source_problems`).

    `kind` says which check found it (policy, metadata, run, robot_method, object, skills_method, unknown_skill,
    keywords) and `subject` the name it is about (an object, a skill), so a caller adding its own checks of the
    same code (the planner's, rvlab.agents.skill_validation) leaves these problems to this pass instead of
    saying them a second time in other words."""

    kind: str
    text: str
    subject: str | None = None

    def __str__(self) -> str:
        return self.text


def _literal_str(node: ast.AST | None) -> str | None:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    return None


def _metadata_problems(decl: MetadataDecl | None) -> list[str]:
    """The SKILL_METADATA the module binds when it runs (the last assignment) must be a complete literal dict."""
    if decl is None:
        return ['missing SKILL_METADATA: add `SKILL_METADATA = {"name": "...", "description": "...", '
                '"tags": [...]}` at the top level']
    line = decl.span.start
    if not decl.is_literal:
        return [f"line {line}: SKILL_METADATA must be a literal dict (strings and lists only)"]
    meta = decl.mapping
    if meta is None:
        return [f"line {line}: SKILL_METADATA must be a dict with name, description and tags"]
    problems = []
    for key in ("name", "description"):
        value = meta.get(key)
        if not isinstance(value, str) or not value.strip():
            problems.append(f"line {line}: SKILL_METADATA[{key!r}] must be a non-empty string")
    if decl.tags is None:
        problems.append(f"line {line}: SKILL_METADATA['tags'] must be a list of strings")
    name = meta.get("name")
    if isinstance(name, str) and name and not valid_skill_name(name):
        problems.append(f"line {line}: SKILL_METADATA['name'] {name!r} must be snake_case: {SKILL_NAME_RULE}")
    return problems


def _run_problems(run: RunDef | None) -> list[str]:
    if run is None:
        return ["missing `def run(robot, **kwargs)`: the skill's entry point"]
    line = run.span.start
    if not run.positional:
        return [f"line {line}: run() must take the robot as its first parameter: `def run(robot, **kwargs)`"]
    problems = []
    if run.positional_only:
        problems.append(f"line {line}: run() must not use positional-only parameters (`/`)")
    if run.vararg is not None:
        problems.append(f"line {line}: run() must not take *{run.vararg}; skills are called "
                        "with keyword arguments only")
    for param in run.positional[1:]:
        if param.required:
            problems.append(f"line {line}: parameter {param.name!r} of run() has no default; give every "
                            f"parameter after robot a default, e.g. `{param.name}=...`, so the skill runs with no "
                            "arguments")
    for param in run.keyword_only:
        if param.required:
            problems.append(f"line {line}: keyword parameter {param.name!r} of run() has no default")
    return problems


def _string_defaults(run: RunDef | None) -> dict[str, str]:
    """Parameters whose default is a string literal (an object name, usually), the robot's included."""
    if run is None:
        return {}
    return {p.name: p.literal for p in run.positional + run.keyword_only
            if p.is_literal and isinstance(p.literal, str)}


def _call_target(node: ast.Call) -> tuple[str, str] | None:
    """('robot', method) or ('skills', method) for `robot.m(...)` / `skills.m(...)` calls."""
    func = node.func
    if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
        return func.value.id, func.attr
    return None


def validate_skill_source(
    source: str | SkillCode,
    known_objects: Iterable[str] | None = None,
    known_skills: Iterable[str] | Mapping[str, Mapping[str, str] | None] | None = None,
    skill_kwargs: KwargsLookup | None = None,
    robot_methods: Iterable[str] | None = None,
) -> list[str]:
    """Problems a planner can fix before the code runs; an empty list means none were found.

    Checks: compiles under the policy; SKILL_METADATA with name/description/tags; `def run(robot, **kwargs)`
    with defaults for every other parameter; robot methods exist; literal object names passed to
    `get_object_position/pose` are known; literal `skills.call("x", ...)` names are known and, when
    `skill_kwargs(name)` (or a mapping `known_skills`) says what the callee accepts, keywords match.
    `source` may be the code's SkillCode when the caller parsed it already (it is then not parsed again).
    """
    return [p.text for p in source_problems(source, known_objects, known_skills, skill_kwargs, robot_methods)]


def source_problems(
    source: str | SkillCode,
    known_objects: Iterable[str] | None = None,
    known_skills: Iterable[str] | Mapping[str, Mapping[str, str] | None] | None = None,
    skill_kwargs: KwargsLookup | None = None,
    robot_methods: Iterable[str] | None = None,
    known_fixtures: Iterable[str] = (),
) -> list[SourceProblem]:
    """`validate_skill_source`'s problems with what each is about (`SourceProblem`): the one pass over the
    skill contract, the policy and the names, which the planner's validation builds on. `known_fixtures` (the
    scene's drawers and lidded boxes): one named where an object belongs is said to be a fixture."""
    problems: list[SourceProblem] = []
    text = source.source if isinstance(source, SkillCode) else source
    try:
        compile_skill(text, "validate")
    except PolicyError as exc:
        problems.extend(SourceProblem("policy", f"line {ln}: {msg}" if ln else msg) for ln, msg in exc.problems)
    try:
        code = code_of(source)  # the caller's model when it parsed the code already
    except CodeUnparsable:
        return problems or [SourceProblem("policy", "the source does not parse")]
    problems.extend(SourceProblem("metadata", p) for p in _metadata_problems(code.bound_metadata))
    run = code.run
    problems.extend(SourceProblem("run", p) for p in _run_problems(run))

    robot_name = (run.robot if run is not None else None) or "robot"
    methods = set(robot_methods or DEFAULT_ROBOT_METHODS)
    objects = set(known_objects) if known_objects is not None else None
    skill_names = set(known_skills) if known_skills is not None else None
    if skill_kwargs is None and isinstance(known_skills, Mapping):
        mapping = known_skills
        skill_kwargs = lambda name: mapping.get(name)  # noqa: E731
    string_params = _string_defaults(run)
    fixtures = set(known_fixtures)

    def object_problem(node: ast.AST, method: str) -> SourceProblem | None:
        if objects is None:
            return None
        name = _literal_str(node)
        origin = ""
        if name is None and isinstance(node, ast.Name) and node.id in string_params:
            name, origin = string_params[node.id], f" (the default of parameter {node.id!r})"
        if name is not None and name in fixtures:  # a small model asked the object calls for a drawer, thrice over
            return SourceProblem("object", f"line {node.lineno}: robot.{method}({name!r}){origin}: {name!r} is a "
                                 f"fixture, not an object: robot.get_handle_pose({name!r}) and "
                                 f"robot.get_joint_state({name!r}) read it", name)
        if name is not None and name not in objects:
            return SourceProblem("object", f"line {node.lineno}: robot.{method}({name!r}){origin}: unknown object "
                                 f"{name!r}; known objects: {', '.join(sorted(objects))}", name)
        return None

    for node in ast.walk(code.tree):
        if not isinstance(node, ast.Call):
            continue
        target = _call_target(node)
        if target is None:
            continue
        owner, method = target
        if owner in (robot_name, "robot"):
            if method not in methods and not (robot_methods is None and method in FIXTURE_ROBOT_METHODS):
                problems.append(SourceProblem("robot_method", f"line {node.lineno}: robot has no method {method!r}; "
                                              f"available: {', '.join(sorted(methods))}", method))
            elif method in OBJECT_NAME_METHODS:
                arg = node.args[0] if node.args else next((k.value for k in node.keywords if k.arg == "name"), None)
                if arg is not None and (problem := object_problem(arg, method)):
                    problems.append(problem)
        elif owner == "skills":
            if method not in SKILLS_METHODS:
                problems.append(SourceProblem("skills_method", f"line {node.lineno}: skills has no method {method!r};"
                                              " use skills.list(), skills.has(name) or skills.call(name, **kwargs)",
                                              method))
                continue
            if method != "call":
                continue
            callee = _literal_str(node.args[0]) if node.args else None
            if callee is None:
                continue
            if skill_names is not None and callee not in skill_names:
                known = ", ".join(sorted(skill_names)) or "none"
                problems.append(SourceProblem("unknown_skill", f"line {node.lineno}: skills.call({callee!r}): no "
                                              f"stored skill named {callee!r}; known skills: {known}", callee))
                continue
            if skill_kwargs is None or any(k.arg is None for k in node.keywords):
                continue
            accepted = skill_kwargs(callee)
            if accepted is None:
                continue
            unknown = [k.arg for k in node.keywords if k.arg not in accepted]
            if unknown:
                described = ", ".join(f"{k}={v}" for k, v in accepted.items()) or "no keyword arguments"
                problems.append(SourceProblem("keywords", f"line {node.lineno}: skills.call({callee!r}) does not "
                                              f"accept {', '.join(map(repr, unknown))}; it accepts: {described}",
                                              callee))
    return problems
