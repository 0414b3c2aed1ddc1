"""A task proposal: what every agent is handed as "the task" (the curriculum proposes it, a person or a task
file gives it, the planner, critic and reflection read it).

`TaskProposal` is the task; `to_prompt_text` is how every prompt shows it and `task_from_text` reads it back
(the scripted stand-in does). `proposal_from_data` coerces a parsed JSON object (an LLM's reply, a ladder
rung) into one, leniently where the meaning is unambiguous; `proposal_data` writes the JSON object form the
ladder and the scripted stand-in answer with. `ProposalResult` is what asking for a task returns.
Validation against a scene is the curriculum's (`rvlab.agents.curriculum.validate_proposal`).
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Iterable, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.goals import vocabulary as ck
from rvlab.goals.check import Check, parse_check, to_dicts
from rvlab.sim.start_state import parse_start

NAME_RE = re.compile(r"^[a-z][a-z0-9_]{2,59}$")


@dataclass
class TaskProposal:
    name: str
    description: str
    success_criteria: str
    checks: list[Check]  # typed where the task enters (see __post_init__); dicts only at the edges (to_dict)
    difficulty: int
    required_skills: list[str] = field(default_factory=list)
    source: str = "curriculum"  # curriculum | user | suite | ladder (fallback when every LLM reply was invalid)
    checks_origin: str = ""  # given tasks: given | phrase_rules | llm | none (rvlab.tasks.given)
    repairs: list[str] = field(default_factory=list)  # mends made to an LLM's checks (rvlab.goals.repair)
    start: dict[str, list[str]] = field(default_factory=dict)  # a declared starting setup (rvlab.sim.start_state)

    def __post_init__(self) -> None:
        """Where a task enters (a model's reply, a task file, a person's edit, a recording read back) its checks
        become typed `Check`s; one that does not validate is kept as written, for the validation that every
        entry runs (`curriculum.validate_proposal`) to refuse with its problem named."""
        self.checks = [c if isinstance(c, Check) else (parse_check(c)[0] or c) for c in self.checks]

    def to_dict(self) -> dict[str, Any]:
        out = {**asdict(replace(self, checks=[])), "checks": to_dicts(self.checks)}
        if not self.start:  # no start: the dict every recording and task file holds, unchanged
            del out["start"]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "TaskProposal":
        return cls(name=str(data["name"]), description=str(data.get("description", "")),
                   success_criteria=str(data.get("success_criteria", "")), checks=list(data.get("checks", [])),
                   difficulty=int(data.get("difficulty", 1)), required_skills=list(data.get("required_skills", [])),
                   source=str(data.get("source", "curriculum")), checks_origin=str(data.get("checks_origin", "")),
                   repairs=[str(r) for r in data.get("repairs", [])], start=parse_start(data.get("start")))

    def to_prompt_text(self) -> str:
        """The task as every other prompt shows it; `Checks:` is one JSON line (read back by `task_from_text`)."""
        return (f"Task: {self.name} (difficulty {self.difficulty})\n"
                f"Description: {prompts.one_line(self.description)}\n"
                f"Success when: {prompts.one_line(self.success_criteria) or 'all checks pass'}\n"
                f"Checks: {json.dumps(to_dicts(self.checks), separators=(', ', ': '))}")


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


@dataclass
class ProposalResult:
    proposal: TaskProposal | None
    problems: list[str]  # of the last reply when no proposal was accepted
    calls: list[prompts.LLMCall] = field(default_factory=list)
    rejected: list[list[str]] = field(default_factory=list)  # problems of each rejected reply, in order
    fallback: bool = False  # every reply was invalid and the ladder's next task was taken instead
    selected: list[str] = field(default_factory=list)  # the accepted reply's selectors, resolved ("checks[0].obj: ...")

    @property
    def ok(self) -> bool:
        return self.proposal is not None


# ---------------------------------------------------------------------------------------- JSON form

PROPOSAL_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {  # every text and list bounded (far above any recorded reply: name 64 characters, description
        # 284, success criteria 166, 3 skills), so constrained decoding closes a string a small model runs on in:
        # the 1.5B model's success criteria ran to the reply's token limit, and such a reply is no JSON at all
        "name": {"type": "string", "maxLength": 80},
        "description": {"type": "string", "maxLength": 600},
        "success_criteria": {"type": "string", "maxLength": 400},
        "checks": {"type": "array", "items": ck.CHECK_SCHEMA, "minItems": 1},
        "difficulty": {"type": "integer", "minimum": 1, "maximum": 10},
        "required_skills": {"type": "array", "items": {"type": "string", "maxLength": 80}, "maxItems": 8},
    },
    "required": ["name", "description", "success_criteria", "checks", "difficulty", "required_skills"],
    "additionalProperties": False,
}
"""For Ollama's `format` (structured output): the model can then only emit a proposal of this shape."""

REQUEST_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"checks": {"type": "array", "items": ck.CHECK_SCHEMA, "minItems": 1}},
    "required": ["checks"],
    "additionalProperties": False,
}
"""A person's words answered: the checks alone. The request already says the rest (its name is derived from
it and it is the description, as for a request the phrase rules read: `user_proposal`), and measured with
qwen2.5-coder:1.5b the name, description and criteria took about half of each reply's 210-487 tokens, and a
name over 60 characters refused a whole derivation whose checks were valid."""


def proposal_data(name: str, description: str, criteria: str, checks: list[dict[str, Any]], difficulty: int,
                  skills: Sequence[str] = ("pick_and_place_cube",)) -> dict[str, Any]:
    """A proposal as the JSON object a model answers with (keys in `PROPOSAL_SCHEMA`'s order)."""
    return {"name": name, "description": description, "success_criteria": criteria, "checks": checks,
            "difficulty": difficulty, "required_skills": list(skills)}


def slug(text: str) -> str:
    return re.sub(r"_+", "_", re.sub(r"[^a-z0-9]+", "_", str(text).strip().lower())).strip("_")


def user_task_name(text: str, completed: Iterable[str]) -> str:
    """`user_<first words>` for a typed task, numbered when that name was already completed."""
    words = [w for w in slug(text).split("_") if w and w not in ("the", "a", "an", "please")][:5]
    base = ("user_" + "_".join(words))[:50].rstrip("_") if words else "user_task"
    done = {c.lower() for c in completed}
    name, n = base, 2
    while name in done:
        name, n = f"{base}_{n}", n + 1
    return name


def user_proposal(text: str, checks: list[Any], completed: Iterable[str] = ()) -> TaskProposal:
    """A person's request as a task, whichever way its checks came (the phrase rules or the model's reply,
    which holds the checks alone: `REQUEST_SCHEMA`): named from its words, described by them, as hard as the
    objects it moves."""
    text = prompts.one_line(text.strip(), 400)
    moved = len(ck.moved_objects([c for c in checks if isinstance(c, Mapping)]))  # the rest validation refuses
    return TaskProposal(name=user_task_name(text, completed), description=text, success_criteria=text,
                        checks=checks, difficulty=min(10, 1 + moved), source="user")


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
        name = slug(raw_name)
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
    try:
        start = parse_start(data.get("start"))
    except ValueError as exc:
        problems.append(str(exc))
        start = {}
    proposal = TaskProposal(name=name, description=prompts.one_line(description, 400),
                            success_criteria=prompts.one_line(criteria, 400), checks=checks, difficulty=difficulty,
                            required_skills=[str(s) for s in skills], source=source, start=start)
    return (None if problems else proposal), problems
