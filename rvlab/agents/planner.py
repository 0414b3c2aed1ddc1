"""The planner agent: writes a skill module for a task, and has it checked statically before it ever runs.

Why static checks: a small model's typical mistakes (an invented object name, a misspelled skill, a wrong
keyword argument, a missing `run`, prose around the code) are all visible in the source. Catching them
here costs nothing, and the problems, worded to name the fix, go back to the model as the next attempt's
feedback instead of a confusing runtime failure. The checks are `rvlab.agents.skill_validation` (re-exported
here); the sandbox policy (`rvlab.sandbox.policy`) is the authority on what may run.

API: `Planner(llm, settings).plan(task, observation, skills, feedback) -> PlanResult`, and the pieces
`build_prompt`, `extract_code`, `validate_skill`, `fixed_prompt_tokens`.
"""

from __future__ import annotations

import ast
import functools
import re
from dataclasses import dataclass, field
from typing import Any, Collection, Iterable, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.agents.call_example import calls_only, names_every_call
from rvlab.agents.ladder_fixtures import too_wide
from rvlab.agents.llm.base import LLMBackend, TokenCallback
from rvlab.agents.naming import UNNAMED, complete_metadata
from rvlab.agents.proposal import TaskProposal
from rvlab.agents.run_defaults import mend_run_defaults, parameter_values
from rvlab.agents.skill_cover import sequence_params
from rvlab.agents.skill_validation import (PlannedSkill, fixed_position_problems, mover_problems,  # noqa: F401
                                          pairing_problems, validate_skill)
from rvlab.agents.subgoals import Decomposition
from rvlab.config import Settings
from rvlab.goals import vocabulary as ck
from rvlab.goals.predicates import fitting_examples
from rvlab.goals.goal import known_objects
from rvlab.sim.robot_api import FIXTURE_API_TEXT
from rvlab.skillcode import CodeUnparsable, SkillCode, parse_code

Obs = Mapping[str, Any]

MAX_FEEDBACK_CHARS = 1800


@dataclass
class PlanResult:
    skill: PlannedSkill
    call: prompts.LLMCall
    mends: list[str] = field(default_factory=list)  # run() defaults set to the task's values (run_defaults)


# ---------------------------------------------------------------------------------------------- prompt

def _task_text(task: TaskProposal) -> str:
    return task.to_prompt_text()


def feedback_section(feedback: Sequence[str]) -> str:
    if not feedback:
        return ""
    parts = []
    for text in feedback:
        text = text.strip()
        parts.append(text if len(text) <= MAX_FEEDBACK_CHARS else text[:MAX_FEEDBACK_CHARS - 3] + "...")
    return ("## Previous attempts (they failed; fix these problems, do not repeat them)\n" + "\n\n".join(parts))


EXAMPLES = ("place", "box", "stack", "line", "steps", "lift", "handle", "push", "turn")
EXAMPLE_PRECEDENCE = ("line", "lift", "box", "stack", "place", "handle")
PUSH_ACTION = "push"  # a move the solver computed for an object too wide to pick (Decomposition.pushes)
TURN_ACTION = "turn"  # an object turned where it stands by the angle its yaw check computes (Decomposition.turns)
"""Which example wins when the checks' predicates name different ones (each predicate names the one that fits
it, `goals.predicates.fitting_examples`): a row over any one object's move, a held object over one set down,
any object's move over a fixture's handle (a drawer kept closed beside a placement is no handle task)."""


def choose_example(task: TaskProposal, mode: str = "matched",
                   subgoal_actions: Sequence[str] = (), keywords: Sequence[str] = ()) -> str:
    """Which few-shot example (`prompts/examples/<name>.py`) fits the task: small models copy the example's
    structure, so it should be the closest kind of task. A composite task (several sub-goals, not all plain
    table placements) gets the example that follows sub-goals in order with a full [x, y, z] target each; a row
    (three objects, or two with a spacing/alignment/order) the several-cubes one; a spacing check with one moving
    object is a placement next to something that stays, so it gets the one-cube example, not a row to copy.
    With `keywords` (the run() parameters the sub-goals ask for) the kind must also agree with them
    (`agreeing_example`). `fixed` always shows the stack example."""
    if mode != "matched":
        return "stack"
    kind = _kind_of_task(task, subgoal_actions)
    return agreeing_example(kind, keywords) if keywords else kind


def agreeing_example(kind: str, keywords: Sequence[str]) -> str:
    """`kind`, or when its run() has a keyword the prompt does not ask for, the first example (EXAMPLES order)
    whose keywords are all among `keywords`; `kind` when none is.

    Why: an example with other parameters contradicts the sub-goals' "run() keyword parameters" line, and a
    small model blends the two. Given the relative-placement example (run(top_cube, bottom_cube)) and sub-goal
    parameters cube_name, target_xy, target_z, the 1.5B model kept the example's body with the sub-goals'
    names and indexed the scene by a coordinate (KeyError), two attempts running. An example whose keywords are
    a subset (it computes the rest itself) does not contradict them, and is kept."""
    asked = set(keywords)
    if set(example_keywords(kind)) <= asked:
        return kind
    return next((name for name in EXAMPLES if set(example_keywords(name)) <= asked), kind)


def example_keywords(name: str) -> tuple[str, ...]:
    """The keyword parameters of an example's run() (after the robot); () when it has none or does not parse."""
    return _run_keywords(prompts.load_example(name))


@functools.lru_cache(maxsize=64)
def _run_keywords(source: str) -> tuple[str, ...]:
    """Cached by the example's text, not its path: reading it is a tenth of parsing it, and an example rewritten
    (a user's prompt dir, a test's temp dir) is parsed afresh whatever its mtime says."""
    try:
        run = parse_code(source).run
    except CodeUnparsable:
        return ()
    return run.keywords if run is not None else ()


def _kind_of_task(task: TaskProposal, subgoal_actions: Sequence[str]) -> str:
    if list(subgoal_actions) in ([PUSH_ACTION], [TURN_ACTION]):
        return subgoal_actions[0]
    if len(subgoal_actions) >= 2 and any(a != "place" for a in subgoal_actions):
        return "steps"
    checks = task.checks
    moved = ck.moving_objects(checks)
    if len(moved) >= 3:
        return "line"
    votes = fitting_examples(checks, several=len(moved) >= 2)
    return next((name for name in EXAMPLE_PRECEDENCE if name in votes), next((v for v in votes if v), "stack"))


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


CALLS_MODE = "calls"  # loop.planner_example: the matched example cut to its calls where the sub-goals name them all
REPLY_FORMS = "planner_reply"  # prompts/planner_reply.toml: what the reply holds, per form


def planner_example(task: TaskProposal, example_mode: str, decomposition: Decomposition | None,
                    skills: Sequence[Any]) -> tuple[str, str]:
    """(the example's code, the reply form it asks for: "module" or "calls"). With `calls`, a task whose sub-goals
    name every call gets the matched example cut to its calls (`call_example.calls_only`) and is asked for run()
    alone; any other task gets the matched example whole, as with `matched`."""
    if example_mode != CALLS_MODE:
        return _example(task, example_mode, decomposition, skills), "module"
    full = _example(task, "matched", decomposition, skills)
    cut = calls_only(full) if names_every_call(decomposition) else None
    return (cut, "calls") if cut else (full, "module")


def reply_form(form: str) -> dict[str, str]:
    """The planner template's lines for a reply form (`prompts/planner_reply.toml`): `check_rule`, `answer`."""
    table = prompts.load_table(REPLY_FORMS)
    lines = table.get(form)
    if not isinstance(lines, dict) or not all(isinstance(lines.get(k), str) for k in ("check_rule", "answer")):
        raise prompts.PromptError(f"prompt table {REPLY_FORMS!r} needs a [{form}] table with check_rule and answer "
                                  f"strings")
    return {"check_rule": lines["check_rule"], "answer": lines["answer"]}


def _example(task: TaskProposal, example_mode: str, decomposition: Decomposition | None,
             skills: Sequence[Any]) -> str:
    if example_mode == "matched" and decomposition is not None and decomposition.whole_by:
        whole = next((s for s in skills if prompts.SkillInfo.from_any(s).name == decomposition.whole_by), None)
        composed = composition_example(whole) if whole is not None else None
        if composed:
            return composed
    actions = [s.action for s in decomposition.subgoals] if decomposition is not None else []
    if decomposition is not None and not actions and decomposition.parameter_names():
        # the task's one move is a push or a turn: its own example (a joint's is the handle one, by predicate)
        actions = [PUSH_ACTION] if decomposition.pushes else [TURN_ACTION] if decomposition.turns else []
    keywords = decomposition.parameter_names() if decomposition is not None else []
    return example_code(choose_example(task, example_mode, actions, keywords))


def fixture_api_section(observation: Obs) -> str:
    """The API lines a scene with fixtures (or an object too wide to grasp) adds after the fixed ones: the robot's
    fixture methods (`rvlab.sim.robot_api.FIXTURE_API_TEXT`, the sandbox offers them in exactly such a scene) and
    the checks of the articulated vocabulary its tasks may carry. Empty elsewhere, so every other scene's prompt
    is the one it always was (`with_fixture_api` puts them after the template's robot methods)."""
    objects = (observation.get("objects") or {}).values()
    extra = tuple(v for v in ck.prompt_vocabulary(observation) if v not in ck.PROMPT_VOCABULARY)
    if not extra and not any(too_wide(o) for o in objects):
        return ""
    text = FIXTURE_API_TEXT
    if extra:
        lines = ck.vocabulary_text(extra).splitlines()
        text += "\n- checks about joints, insides and yaws a task may carry:\n" + "\n".join("  " + x for x in lines)
    return text


def with_fixture_api(prompt: str, section: str) -> str:
    """`prompt` with `section` after the last line of its first run of `- robot.` API lines (a user's template
    without one: at the end), so the template file, every placeholder and every other scene's prompt stay as
    they are."""
    if not section:
        return prompt
    lines = prompt.split("\n")
    first = next((i for i, line in enumerate(lines) if line.startswith("- robot.")), None)
    if first is None:
        return prompt.rstrip("\n") + "\n" + section + "\n"
    last = first
    while last + 1 < len(lines) and lines[last + 1].startswith("- robot."):
        last += 1
    return "\n".join(lines[:last + 1] + section.split("\n") + lines[last + 1:])


def build_prompt(task: TaskProposal, observation: Obs, skills: Iterable[Any] = (),
                 feedback: Sequence[str] = (), example_mode: str = "matched",
                 decomposition: Decomposition | None = None) -> str:
    """Render `prompts/planner.txt`: API and rules (fixed), the matched example (cut to its calls with `calls`,
    and the reply asked for with it), retrieved skills, scene, task, its sub-goals (`rvlab.agents.decompose`),
    prior feedback."""
    skills = list(skills)
    if decomposition is not None:
        skills = _called_first(skills, decomposition.shown_skills())
    example, form = planner_example(task, example_mode, decomposition, skills)
    text = prompts.render("planner", skills=prompts.format_skills(skills),
                          observation=prompts.format_observation(observation),
                          task=_task_text(task), feedback=feedback_section(feedback),
                          subgoals=decomposition.prompt_text(relative_read=form == "calls",
                                                             only=_run_keywords(example) if form == "calls" else ())
                          if decomposition is not None else "",
                          example=example, **reply_form(form))
    return with_fixture_api(text, fixture_api_section(observation))


def fixed_prompt_tokens() -> int:
    """Estimated tokens of the planner template alone (what every planner call pays before any content)."""
    template = prompts.load_template("planner")
    values = {k: "" for k in prompts.placeholders(template)} | reply_form("module")
    return prompts.count_tokens(prompts.render_text(template, values))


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


# ---------------------------------------------------------------------------------------------- agent

def _parsed(code: str) -> SkillCode | None:
    """The code's model, or None when it does not parse (validation then says why, in its own words)."""
    try:
        return parse_code(code)
    except CodeUnparsable:
        return None


def _with_signatures(shown: Sequence[Any], others: Iterable[Any]) -> list[Any]:
    """The shown skills plus every other callable skill, by name (the shown entry wins)."""
    names = {prompts.SkillInfo.from_any(s).name for s in shown}
    return list(shown) + [s for s in others if prompts.SkillInfo.from_any(s).name not in names]


class Planner:
    """Asks the LLM for the skill and validates it. One call per attempt; the loop owns the retries."""

    def __init__(self, llm: LLMBackend, settings: Settings) -> None:
        self.llm, self.settings = llm, settings

    def plan(self, task: TaskProposal, observation: Obs, skills: Iterable[Any] = (),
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
        mends: list[str] = []
        model = _parsed(code)  # the one parse of this attempt's code, handed on (re-parsed only when rewritten)
        if decomposition is not None:
            code, mends = mend_run_defaults(model or code, parameter_values(decomposition.parameters()),
                                            numbers=decomposition.move_figures())
        skill = self.validate(model if model is not None and not mends else code, task, observation, skills,
                              known_skills, callable_skills=callable_skills, decomposition=decomposition)
        skill.problems = problems + skill.problems if problems else skill.problems
        return PlanResult(skill=skill, call=call, mends=mends)

    @staticmethod
    def validate(code: str | SkillCode, task: TaskProposal, observation: Obs, skills: Iterable[Any] = (),
                 known_skills: Collection[str] | None = None, *,
                 callable_skills: Iterable[Any] = (), decomposition: Decomposition | None = None) -> PlannedSkill:
        """The checks every piece of code gets before it runs: generated, or edited by a person. `skills` and
        `callable_skills` as in `plan`; `decomposition` lets a refusal quote the sub-goals' objects."""
        # A missing or malformed name, description or tags never costs an attempt: the store derives the
        # final name and description anyway (rvlab.library.naming).
        model = code if isinstance(code, SkillCode) else _parsed(code)
        source = model.source if model is not None else str(code)
        completed = complete_metadata(model or source, UNNAMED, task.description)
        if completed != source:  # SKILL_METADATA was completed: the rewritten source is read once more
            model = _parsed(completed)
        skill = validate_skill(model or completed, known_objects=known_objects(observation), known_skills=known_skills,
                               skills=_with_signatures(list(skills), callable_skills),
                               known_fixtures=list(observation.get("articulated") or {}))
        order = [g.obj for g in decomposition.subgoals] if decomposition is not None else []
        skill.problems += mover_problems(skill.params, task.checks, order)
        skill.problems += pairing_problems(skill.params, [g.target for g in decomposition.subgoals]
                                           if decomposition is not None else [])
        skill.problems += fixed_position_problems(skill.model if skill.model is not None else completed,
                                                  observation, task.checks)
        return skill
