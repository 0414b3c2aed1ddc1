"""The planner agent: writes a skill module for a task, and checks it statically before it ever runs.

Why static checks: a small model's typical mistakes (an invented object name, a misspelled skill, a wrong
keyword argument, a missing `run`, prose around the code) are all visible in the source. Catching them
here costs nothing, and the problems, worded to name the fix, go back to the model as the next attempt's
feedback instead of a confusing runtime failure. The sandbox policy (`rvlab.sandbox.policy`) is the
authority on what may run; this module adds the skill-contract checks on top of it.

API: `Planner(llm, settings).plan(task, observation, skills, feedback) -> PlanResult`, and the pieces
`build_prompt`, `extract_code`, `validate_skill`, `fixed_prompt_tokens`.
"""

from __future__ import annotations

import ast
import difflib
import json
import re
from dataclasses import dataclass, field
from typing import Any, Collection, Iterable, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.agents import prompts
from rvlab.agents.proposal import TaskProposal
from rvlab.agents.decompose import Decomposition, sequence_params
from rvlab.agents.llm.base import LLMBackend, TokenCallback
from rvlab.config import Settings
from rvlab.agents.naming import complete_metadata

Obs = Mapping[str, Any]

MAX_FEEDBACK_CHARS = 1800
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

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "name": self.name, "description": self.description, "problems": self.problems,
                "params": self.params, "tags": self.tags, "calls": self.calls}


@dataclass
class PlanResult:
    skill: PlannedSkill
    call: prompts.LLMCall


# ---------------------------------------------------------------------------------------------- prompt

def _task_text(task: TaskProposal | Mapping[str, Any]) -> str:
    proposal = task if isinstance(task, TaskProposal) else TaskProposal.from_dict(task)
    return proposal.to_prompt_text()


def feedback_section(feedback: Sequence[str]) -> str:
    if not feedback:
        return ""
    parts = []
    for text in feedback:
        text = text.strip()
        parts.append(text if len(text) <= MAX_FEEDBACK_CHARS else text[:MAX_FEEDBACK_CHARS - 3] + "...")
    return ("## Previous attempts (they failed; fix these problems, do not repeat them)\n" + "\n\n".join(parts))


EXAMPLE_FOR_PREDICATE = {"near_xy": "place", "at": "place", "on_table": "place", "in_box": "box", "on_top": "stack",
                         "stack": "stack", "height_of": "stack", "lifted": "lift"}
EXAMPLES = ("place", "box", "stack", "line", "steps", "lift")


def choose_example(task: TaskProposal | Mapping[str, Any], mode: str = "matched",
                   subgoal_actions: Sequence[str] = ()) -> str:
    """Which few-shot example (`prompts/examples/<name>.py`) fits the task: small models copy the example's
    structure, so it should be the closest kind of task. A composite task (several sub-goals, not all plain
    table placements) gets the example that follows sub-goals in order with a full [x, y, z] target each; a row
    (three objects, or two with a spacing/alignment/order) the several-cubes one; a spacing check with one moving
    object is a placement next to something that stays, so it gets the one-cube example, not a row to copy.
    `fixed` always shows the stack example."""
    if mode != "matched":
        return "stack"
    if len(subgoal_actions) >= 2 and any(a != "place" for a in subgoal_actions):
        return "steps"
    checks = task.checks if isinstance(task, TaskProposal) else list(task.get("checks") or [])
    moved = _moving_objects(checks)
    if len(moved) >= 3 or (len(moved) >= 2 and any(c.get("check") in ("aligned", "spacing", "order") for c in checks)):
        return "line"
    votes = [EXAMPLE_FOR_PREDICATE.get(str(c.get("check")), "") for c in checks]
    for name in ("lift", "box", "stack", "place"):
        if name in votes:
            return name
    return "stack"


def _moving_objects(checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """The objects the checks move, less those an `unchanged` check keeps in place (a spacing check names its
    reference object too, which stays put when `unchanged` excepts only the other)."""
    moved = ck.moved_objects(checks)
    kept_free = [set(c["except"]) for c in checks if c.get("check") == "unchanged" and isinstance(c.get("except"), list)]
    return [m for m in moved if all(m in free for free in kept_free)]


def _called_first(skills: list[Any], called: Sequence[str]) -> list[Any]:
    """The retrieved skills with those the sub-goal calls use first, in step order: a small model copies the
    first skill listed (a one-cube placement copied a three-cube skill ranked above the one its sub-goal
    called); the rest keep their retrieval order."""
    rank = {name: i for i, name in enumerate(called)}
    return sorted(skills, key=lambda s: rank.get(prompts.SkillInfo.from_any(s).name, len(rank)))


def example_code(name: str) -> str:
    return prompts.load_example(name).rstrip() + "\n"


COMPOSE_TEMPLATE = "compose.tmpl"


def composition_example(skill: Any) -> str | None:
    """The few-shot example for a task one learned skill does in one call (`Decomposition.whole_call`): a skill
    whose run() is that one call and a check, with the learned skill's own keywords and defaults (the task it
    was verified on), never this task's values.

    Why: a small model copies the example's structure. Shown the flat loop over pick_and_place_cube, it copied
    the loop in all six recorded tasks whose sub-goals offered the one call, so no learned skill called another.
    Built from the library skill's signature (any sequence skill), so it names no task."""
    seq = sequence_params(skill)
    if seq is None:
        return None
    names_kw, targets_kw, names, targets = seq
    template = prompts.load_example_template(COMPOSE_TEMPLATE)
    return prompts.render_text(template, {"skill": prompts.SkillInfo.from_any(skill).name, "names_kw": names_kw,
                                          "targets_kw": targets_kw, "names": prompts.literal(names),
                                          "targets": prompts.literal(targets)}, COMPOSE_TEMPLATE)


def _example(task: TaskProposal | Mapping[str, Any], example_mode: str, decomposition: Decomposition | None,
             skills: Sequence[Any]) -> str:
    if example_mode == "matched" and decomposition is not None and decomposition.whole_by:
        whole = next((s for s in skills if prompts.SkillInfo.from_any(s).name == decomposition.whole_by), None)
        composed = composition_example(whole) if whole is not None else None
        if composed:
            return composed
    actions = [s.action for s in decomposition.subgoals] if decomposition is not None else []
    return example_code(choose_example(task, example_mode, actions))


def build_prompt(task: TaskProposal | Mapping[str, Any], observation: Obs, skills: Iterable[Any] = (),
                 feedback: Sequence[str] = (), example_mode: str = "matched",
                 decomposition: Decomposition | None = None) -> str:
    """Render `prompts/planner.txt`: API and rules (fixed), the matched example, retrieved skills, scene, task,
    its sub-goals (`rvlab.agents.decompose`), prior feedback."""
    skills = list(skills)
    if decomposition is not None:
        skills = _called_first(skills, decomposition.shown_skills())
    return prompts.render("planner", skills=prompts.format_skills(skills), observation=prompts.format_observation(observation),
                          task=_task_text(task), feedback=feedback_section(feedback),
                          subgoals=decomposition.prompt_text() if decomposition is not None else "",
                          example=_example(task, example_mode, decomposition, skills))


def fixed_prompt_tokens() -> int:
    """Estimated tokens of the planner template alone (what every planner call pays before any content)."""
    template = prompts.load_template("planner")
    return prompts.count_tokens(prompts.render_text(template, {k: "" for k in prompts.placeholders(template)}))


# ----------------------------------------------------------------------------------------- extraction

_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_+-]*)[ \t]*\n(.*?)(?:```|\Z)", re.S)
_CODE_START = re.compile(r"^(import |from |SKILL_METADATA|def |@|#|[A-Za-z_]\w* ?=)")


def _parses(code: str) -> bool:
    try:
        ast.parse(code)
        return True
    except SyntaxError:
        return False


def extract_code(text: str) -> tuple[str, list[str]]:
    """The skill source in an LLM reply: (code, problems).

    Handles one or several fenced blocks (the one defining `run`, preferring one that also defines
    SKILL_METADATA; the last such block when the model corrected itself; blocks joined when metadata and
    run came separately), an unterminated fence (the reply hit the token limit), and no fences at all
    (the code is cut from the first code-looking line, trailing prose dropped).
    """
    blocks = [(lang.lower(), body.strip("\n")) for lang, body in _FENCE.findall(text or "")]
    blocks = [(lang, body) for lang, body in blocks if lang in ("", "python", "py", "python3") and body.strip()]
    if blocks:
        full = [b for _, b in blocks if "def run" in b and "SKILL_METADATA" in b]
        if full:
            return full[-1].strip() + "\n", []
        with_run = [b for _, b in blocks if "def run" in b]
        joined = "\n\n".join(b for _, b in blocks)
        if with_run and "SKILL_METADATA" in joined and _parses(joined):
            return joined.strip() + "\n", []
        if with_run:
            return with_run[-1].strip() + "\n", []
        return blocks[-1][1].strip() + "\n", []
    lines = (text or "").splitlines()
    if "def run" not in (text or ""):
        return "", ["no Python code found; reply with one ```python block containing SKILL_METADATA and "
                    "def run(robot, ...)"]
    start = next((i for i, line in enumerate(lines) if _CODE_START.match(line)), 0)
    for end in range(len(lines), start, -1):
        candidate = "\n".join(lines[start:end]).strip()
        if "def run" in candidate and _parses(candidate):
            return candidate + "\n", []
    return "\n".join(lines[start:]).strip() + "\n", []


# ----------------------------------------------------------------------------------------- validation

def _policy_problems(code: str, known_objects: Collection[str] | None, known_skills: Collection[str] | None
                     ) -> list[str]:
    """The sandbox policy's verdict; a local equivalent while `rvlab.sandbox.policy` is not available."""
    try:
        from rvlab.sandbox.policy import validate_skill_source  # type: ignore[import-not-found]
    except ImportError:
        return _fallback_policy(code)
    kwargs: dict[str, Any] = {}
    if known_objects is not None:
        kwargs["known_objects"] = list(known_objects)
    if known_skills is not None:
        kwargs["known_skills"] = list(known_skills)
    return [str(p) for p in validate_skill_source(code, **kwargs)]


def _fallback_policy(code: str) -> list[str]:
    """RestrictedPython's compile errors plus the import rule (only `math`)."""
    problems: list[str] = []
    try:
        from RestrictedPython import compile_restricted_exec
        result = compile_restricted_exec(code, filename="<skill>")
        problems += [str(e) for e in result.errors]
    except ImportError:  # pragma: no cover - RestrictedPython is a dependency
        pass
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            bad = [a.name for a in node.names if a.name != "math"]
            if bad:
                problems.append(f"line {node.lineno}: import of {', '.join(bad)} is not allowed; only `import math`")
        elif isinstance(node, ast.ImportFrom):
            problems.append(f"line {node.lineno}: `from {node.module} import ...` is not allowed; only `import math`")
    return problems


def _literal(node: ast.AST) -> Any:
    try:
        return ast.literal_eval(node)
    except (ValueError, SyntaxError, TypeError):
        return ast.unparse(node)


def _run_params(fn: ast.FunctionDef) -> tuple[dict[str, Any], list[str]]:
    problems: list[str] = []
    args = fn.args
    positional = args.posonlyargs + args.args
    if not positional or positional[0].arg != "robot":
        problems.append(f"line {fn.lineno}: run's first parameter must be `robot`: def run(robot, name=default, ...)")
    rest = positional[1:]
    defaults = [None] * (len(positional) - len(args.defaults)) + list(args.defaults)
    params: dict[str, Any] = {}
    for arg, default in zip(positional, defaults):
        if arg in rest:
            if default is None:
                problems.append(f"line {fn.lineno}: parameter {arg.arg!r} of run needs a default value taken from "
                                f"the task, e.g. {arg.arg}=...")
            else:
                params[arg.arg] = _literal(default)
    for arg, default in zip(args.kwonlyargs, args.kw_defaults):
        if default is None:
            problems.append(f"line {fn.lineno}: parameter {arg.arg!r} of run needs a default value")
        else:
            params[arg.arg] = _literal(default)
    if args.vararg is not None:
        problems.append(f"line {fn.lineno}: run must not take *{args.vararg.arg}; use keyword parameters with defaults")
    if args.posonlyargs:
        problems.append(f"line {fn.lineno}: run must not use positional-only parameters (/)")
    return params, problems


def _metadata(tree: ast.Module) -> tuple[dict[str, Any] | None, ast.AST | None, list[str]]:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "SKILL_METADATA"
                                                for t in node.targets):
            try:
                value = ast.literal_eval(node.value)
            except (ValueError, SyntaxError, TypeError):
                return None, node, [f"line {node.lineno}: SKILL_METADATA must be a literal dict of strings"]
            if not isinstance(value, dict):
                return None, node, [f"line {node.lineno}: SKILL_METADATA must be a dict"]
            return value, node, []
    return None, None, ['SKILL_METADATA is missing; start the module with SKILL_METADATA = {"name": "...", '
                        '"description": "...", "tags": ["..."]}']


def _object_problems(tree: ast.Module, metadata_node: ast.AST | None, known_objects: Collection[str]) -> list[str]:
    """String literals that are meant as object names but are not in the scene."""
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
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == "run":
            args = node.args.posonlyargs + node.args.args
            defaults = [None] * (len(args) - len(node.args.defaults)) + list(node.args.defaults)
            pairs = list(zip(args, defaults)) + list(zip(node.args.kwonlyargs, node.args.kw_defaults))
            for arg, default in pairs:
                if default is None or not OBJECT_KWARG_RE.search(arg.arg):
                    continue
                value = _literal(default)
                for item in value if isinstance(value, list) else [value]:
                    if isinstance(item, str):
                        flag(item, node.lineno)
    return [f"line {line}: unknown object {value!r}; objects are {allowed}" for value, line in flagged.items()]


def _skill_call_problems(tree: ast.Module, known_skills: Collection[str] | None,
                         skill_params: Mapping[str, prompts.SkillInfo]) -> tuple[list[str], list[str]]:
    calls: list[str] = []
    problems: list[str] = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "call"
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "skills"):
            continue
        if not node.args or not isinstance(node.args[0], ast.Constant) or not isinstance(node.args[0].value, str):
            continue
        name = node.args[0].value
        if name not in calls:
            calls.append(name)
        if known_skills is not None and name not in known_skills:
            problems.append(f"line {node.lineno}: unknown skill {name!r}; skills are {', '.join(sorted(known_skills))}")
            continue
        info = skill_params.get(name)
        if info is None or info.accepts_any_kwargs or not info.params:
            continue
        for kw in node.keywords:
            if kw.arg is not None and kw.arg not in info.params:
                problems.append(f"line {node.lineno}: skills.call({name!r}) has no keyword {kw.arg!r}; it accepts "
                                f"{', '.join(info.params)}")
        if len(node.args) > 1:
            problems.append(f"line {node.lineno}: pass arguments to skills.call({name!r}) by keyword "
                            f"({', '.join(info.params)})")
    return calls, problems


def validate_skill(code: str, *, known_objects: Collection[str] | None = None,
                   known_skills: Collection[str] | None = None, skills: Iterable[Any] = (),
                   ) -> PlannedSkill:
    """Check a skill module before it runs; every problem names the line and the fix.

    `skills` (SkillInfo-like) supply callee keyword arguments; `known_skills` defaults to their names.
    """
    infos = {i.name: i for i in (prompts.SkillInfo.from_any(s) for s in skills)}
    if known_skills is None and infos:
        known_skills = list(infos)
    if not code.strip():
        return PlannedSkill(code, "", "", ["the reply contained no code"])
    try:
        tree = ast.parse(code)
    except SyntaxError as exc:
        line = (exc.text or "").strip()
        return PlannedSkill(code, "", "", [f"syntax error at line {exc.lineno}: {exc.msg}" + (f": {line}" if line else "")])
    problems: list[str] = []
    metadata, metadata_node, meta_problems = _metadata(tree)
    problems += meta_problems
    name = description = ""
    tags: list[str] = []
    if metadata is not None:
        name = metadata.get("name") if isinstance(metadata.get("name"), str) else ""
        description = metadata.get("description") if isinstance(metadata.get("description"), str) else ""
        raw_tags = metadata.get("tags")  # required by the sandbox policy (the library would default it)
        if not name:
            problems.append("SKILL_METADATA needs \"name\": a generic snake_case skill name")
        if not description.strip():
            problems.append("SKILL_METADATA needs \"description\": one sentence saying what the skill does in general")
        if not isinstance(raw_tags, list) or not all(isinstance(t, str) for t in raw_tags):
            problems.append("SKILL_METADATA needs 'tags': a list of strings, e.g. [\"stack\", \"cube\"]")
        else:
            tags = list(raw_tags)
    runs = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "run"]
    params: dict[str, Any] = {}
    if not runs:
        problems.append("def run(robot, ...) is missing at the top level of the module")
    else:
        params, run_problems = _run_params(runs[-1])
        problems += run_problems
        if not any(isinstance(n, ast.Return) and n.value is not None for n in ast.walk(runs[-1])):
            problems.append("run never returns a value; return True when the task is verifiably done, else False")
    calls, call_problems = _skill_call_problems(tree, known_skills, infos)
    problems += call_problems
    if known_objects is not None:
        problems += _object_problems(tree, metadata_node, known_objects)
    problems += _new_problems(_policy_problems(code, known_objects, known_skills), problems)
    return PlannedSkill(code=code, name=name, description=description, problems=_dedupe(problems), params=params,
                        tags=tags, calls=calls)


def _new_problems(policy: Iterable[str], ours: Sequence[str]) -> list[str]:
    """The policy's problems that do not repeat ours in other words (a shared quoted name, like
    'cube_rde', means the same mistake; one clear message is better than two)."""
    seen = {q for p in ours for q in re.findall(r"'([^']+)'", p)}
    return [p for p in policy if p not in ours and not set(re.findall(r"'([^']+)'", p)) & seen]


def _dedupe(items: Iterable[str]) -> list[str]:
    out: list[str] = []
    for item in items:
        if item not in out:
            out.append(item)
    return out


# ---------------------------------------------------------------------------------------------- agent

def _with_signatures(shown: Sequence[Any], others: Iterable[Any]) -> list[Any]:
    """The shown skills plus every other callable skill, by name (the shown entry wins)."""
    names = {prompts.SkillInfo.from_any(s).name for s in shown}
    return list(shown) + [s for s in others if prompts.SkillInfo.from_any(s).name not in names]


class Planner:
    """Asks the LLM for the skill and validates it. One call per attempt; the loop owns the retries."""

    def __init__(self, llm: LLMBackend, settings: Settings) -> None:
        self.llm, self.settings = llm, settings

    def plan(self, task: TaskProposal | Mapping[str, Any], observation: Obs, skills: Iterable[Any] = (),
             feedback: Sequence[str] = (), *, known_skills: Collection[str] | None = None,
             callable_skills: Iterable[Any] = (), decomposition: Decomposition | None = None,
             on_token: TokenCallback | None = None) -> PlanResult:
        """`skills`: the retrieved top-k (shown in the prompt); `known_skills`: every callable name
        (defaults to the shown ones); `callable_skills`: every library skill whose keyword arguments the
        validation should know (a model also calls skills it was not shown, with invented arguments)."""
        skills = list(skills)
        text = build_prompt(task, observation, skills, feedback, self.settings.loop.planner_example, decomposition)
        call = prompts.ask(self.llm, self.settings, "planner", text, on_token=on_token)
        code, problems = extract_code(call.response.text)
        skill = self.validate(code, task, observation, skills, known_skills, callable_skills=callable_skills,
                              decomposition=decomposition)
        skill.problems = problems + skill.problems if problems else skill.problems
        return PlanResult(skill=skill, call=call)

    @staticmethod
    def validate(code: str, task: TaskProposal | Mapping[str, Any], observation: Obs, skills: Iterable[Any] = (),
                 known_skills: Collection[str] | None = None, *,
                 callable_skills: Iterable[Any] = (), decomposition: Decomposition | None = None) -> PlannedSkill:
        """The checks every piece of code gets before it runs: generated, or edited by a person. `skills` and
        `callable_skills` as in `plan`; `decomposition` lets a refusal quote the sub-goals' objects."""
        proposal = task if isinstance(task, TaskProposal) else TaskProposal.from_dict(task)
        # A missing or malformed name, description or tags never costs an attempt: the store derives the
        # final name and description anyway (rvlab.library.naming).
        code = complete_metadata(code, "learned_skill", proposal.description)
        skill = validate_skill(code, known_objects=prompts.known_objects(observation), known_skills=known_skills,
                               skills=_with_signatures(list(skills), callable_skills))
        order = [g.obj for g in decomposition.subgoals] if decomposition is not None else []
        skill.problems += mover_problems(skill.params, proposal.checks, order)
        skill.problems += fixed_position_problems(code, observation, proposal.checks)
        return skill


SAME_SPOT = 0.005
"""A literal this close (in x and y) to where an object is now names that spot, not a coincidence."""


def _point_literal(node: ast.AST) -> list[float] | None:
    if not isinstance(node, (ast.List, ast.Tuple)) or len(node.elts) not in (2, 3):
        return None
    values = [_literal(e) for e in node.elts]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return None
    return [float(v) for v in values]


def fixed_position_problems(code: str, observation: Obs, checks: Sequence[Mapping[str, Any]]) -> list[str]:
    """An [x, y] or [x, y, z] literal in run()'s body at the spot where an object is now: the skill works on this
    layout only (rule 2). run()'s defaults and the task's own targets are exempt, since those are the task's
    numbers (a swap's targets are where the other cube is now).

    Seen with the 1.5B model: a stored stack skill called pick_and_place_cube with target_xy=[0.55, -0.1], where
    its bottom cube stood when it was learned; it passed there, failed every seeded layout, and every later task
    that called it stacked onto empty table."""
    try:
        tree = ast.parse(code)
    except SyntaxError:
        return []
    runs = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "run"]
    if not runs:
        return []
    run = runs[-1]
    defaults = {id(d) for d in run.args.defaults + [d for d in run.args.kw_defaults if d is not None]}
    in_defaults = {id(n) for d in run.args.defaults + [d for d in run.args.kw_defaults if d is not None]
                   for n in ast.walk(d)} | defaults
    targets = [list(c.get("xy") or c.get("xyz"))[:2] for c in checks if c.get("check") in ("near_xy", "at")
               and isinstance(c.get("xy") or c.get("xyz"), (list, tuple))]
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
    moved = ck.moved_objects(checks)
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
