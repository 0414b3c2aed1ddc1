"""Task files: one task or a list of tasks as data (TOML, or JSON), each with a name, a description and
optional checks, scene and seed.

Why a file format of our own instead of the curriculum's JSON: people write tasks by hand, several at a
time, and name them the way they think of them (`stack_yellow_on_blue`); a suite is the same file with a
name. The format is documented in README.md ("Tasks from people") and every error names the file, the task
and the field, so a typo costs one line, not a traceback.

    name = "offladder"          # optional: the suite's name (default: the file's stem)
    scene = "tabletop"          # optional: default scene of every task
    seed = 0                    # optional: default layout seed (omit: the scene's fixed layout)
    [[tasks]]
    name = "stack_yellow_on_blue"
    description = "Stack cube_yellow on top of cube_blue."
    checks = [{check = "on_top", a = "cube_yellow", b = "cube_blue"}]   # optional
    judge = [{check = "on_top", a = "cube_yellow", b = "cube_blue"}]    # optional: what was meant (hidden)

A file without `[[tasks]]` is a single task (its own name, description, checks, ...).

A task's `judge` is what the person meant, in the checks vocabulary: a words suite's way to measure "done as
meant" (`rvlab.runs.meant`) against rvlab's own "verified". It is kept apart from the task (`TaskFile.judges`,
never a `TaskSpec` field), so nothing that hands a task on (proposal, prompts, events, `tasks.json`) can carry it.
"""

from __future__ import annotations

import json
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

from rvlab.config import MAX_SEED
from rvlab.nesting import NestingError, loads_json, loads_toml
from rvlab.textsafe import echo

TASK_NAME_RE = re.compile(r"^[a-z][a-z0-9_]{2,59}$")
TASK_KEYS = ("name", "description", "success_criteria", "difficulty", "checks", "scene", "seed", "required_skills")
JUDGE_KEY = "judge"  # read by the file only, never a TaskSpec field (see the module docstring)
FILE_KEYS = ("name", "description", "scene", "seed", "tasks")


class TaskFileError(ValueError):
    """A task file that cannot be used; the message names the file, the task and the field."""


@dataclass
class TaskSpec:
    """One task as a person wrote it; turned into a validated proposal against its scene at run time."""

    name: str
    description: str
    success_criteria: str = ""
    checks: list[dict[str, Any]] | None = None  # None: derive them from the description
    difficulty: int | None = None
    scene: str | None = None
    seed: int | None = None
    required_skills: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "TaskSpec":
        return cls(**{k: data[k] for k in TASK_KEYS if k in data})


@dataclass
class TaskFile:
    """A parsed task file; `scene`/`seed` are the file-level defaults, kept so an error in one can name the
    file's field rather than every task that inherited it."""

    name: str
    description: str
    path: Path | None
    tasks: list[TaskSpec]
    label: str = ""
    scene: str | None = None
    seed: int | None = None
    single: bool = False  # a file without [[tasks]]: its one task is the file itself
    judges: dict[str, list[dict[str, Any]]] = field(default_factory=dict)  # task name -> its hidden judge

    def where(self, index: int) -> str:
        """The prefix every error about task `index` starts with, as parsing writes it."""
        task = "task" if self.single else f"tasks[{index}]"
        return f"{self.label}: {task} ({self.tasks[index].name})"


def _task(raw: Any, where: str, defaults: Mapping[str, Any]) -> TaskSpec:
    if not isinstance(raw, Mapping):
        raise TaskFileError(f"{where}: a task must be a table with name and description, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(TASK_KEYS) - {JUDGE_KEY})
    if unknown:
        raise TaskFileError(f"{where}: unknown field {echo(unknown[0])}; fields are {', '.join(TASK_KEYS)}, "
                            f"{JUDGE_KEY}")
    name = raw.get("name")
    if not isinstance(name, str) or not TASK_NAME_RE.match(name):
        raise TaskFileError(f"{where}.name: {echo(name)} must be snake_case (a-z, 0-9, _), 3-60 characters, "
                            "starting with a letter")
    where = f"{where} ({name})"
    description = raw.get("description")
    if not isinstance(description, str) or not description.strip():
        raise TaskFileError(f"{where}.description: required, one or more sentences saying what to do")
    criteria = raw.get("success_criteria", "")
    if not isinstance(criteria, str):
        raise TaskFileError(f"{where}.success_criteria: must be a string")
    checks = raw.get("checks")
    if checks is not None and (not isinstance(checks, list) or not all(isinstance(c, Mapping) for c in checks)):
        raise TaskFileError(f"{where}.checks: must be a list of check tables like "
                            '{check = "in_box", obj = "cube_red"} (see `rvlab solve --help` for the predicates)')
    difficulty = raw.get("difficulty")
    if difficulty is not None and (isinstance(difficulty, bool) or not isinstance(difficulty, int)
                                   or not 1 <= difficulty <= 10):
        raise TaskFileError(f"{where}.difficulty: must be an integer from 1 to 10, got {echo(difficulty)}")
    scene = raw.get("scene", defaults.get("scene"))
    if scene is not None and (not isinstance(scene, str) or not scene.strip()):
        raise TaskFileError(f"{where}.scene: must be a scene name (see `rvlab scene list`) or a path")
    seed = raw.get("seed", defaults.get("seed"))
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED):
        raise TaskFileError(f"{where}.seed: must be an integer from 0 to {MAX_SEED}, got {echo(seed)}")
    skills = raw.get("required_skills", [])
    if not isinstance(skills, list) or not all(isinstance(s, str) for s in skills):
        raise TaskFileError(f"{where}.required_skills: must be a list of skill names")
    return TaskSpec(name=name, description=" ".join(description.split()), success_criteria=criteria.strip(),
                    checks=[dict(c) for c in checks] if checks is not None else None, difficulty=difficulty,
                    scene=scene, seed=seed, required_skills=list(skills))


def _judge(raw: Mapping[str, Any], where: str) -> list[dict[str, Any]] | None:
    """A task's `judge` as data (None when it has none); checked against the vocabulary and the scene where it
    is evaluated (`rvlab.runs.meant`), which knows the scene."""
    judge = raw.get(JUDGE_KEY)
    if judge is None:
        return None
    if not isinstance(judge, list) or not judge or not all(isinstance(c, Mapping) for c in judge):
        raise TaskFileError(f"{where}.{JUDGE_KEY}: must be a non-empty list of check tables like "
                            '{check = "in_box", obj = "cube_red"}: what the person meant')
    return [dict(c) for c in judge]


def _judges(raws: list[Any], tasks: list[TaskSpec], where: list[str]) -> dict[str, list[dict[str, Any]]]:
    out = {}
    for raw, task, at in zip(raws, tasks, where):
        judge = _judge(raw, f"{at} ({task.name})")
        if judge is not None:
            out[task.name] = judge
    return out


def _no_tasks(label: str) -> TaskFileError:
    """An empty document, `tasks = []` or only file-level fields: said as such, rather than as the first
    field a single task would lack."""
    return TaskFileError(f"no tasks in {label}: give [[tasks]] tables, each with a name and a description "
                         "(README, 'Tasks from people')")


def parse_task_data(data: Any, label: str, default_name: str = "tasks", path: Path | None = None) -> TaskFile:
    """A parsed TOML/JSON document -> TaskFile. `label` prefixes every error (the file's path)."""
    if isinstance(data, list):
        data = {"tasks": data}
    if not isinstance(data, Mapping):
        raise TaskFileError(f"{label}: expected a table of tasks, got {type(data).__name__}")
    if "tasks" not in data:
        if not set(data) - {"name", "scene", "seed"}:
            raise _no_tasks(label)
        task = _task(data, f"{label}: task", {})
        return TaskFile(default_name, "", path, [task], label=label, single=True,
                        judges=_judges([data], [task], [f"{label}: task"]))
    unknown = sorted(set(data) - set(FILE_KEYS))
    if unknown:
        raise TaskFileError(f"{label}: unknown top-level field {echo(unknown[0])}; fields are "
                            f"{', '.join(FILE_KEYS)} (tasks go in [[tasks]] tables)")
    raw_tasks = data["tasks"]
    if raw_tasks == []:
        raise _no_tasks(label)
    if not isinstance(raw_tasks, list):
        raise TaskFileError(f"{label}: 'tasks' must be a list of [[tasks]] tables")
    defaults = {"scene": data.get("scene"), "seed": data.get("seed")}
    tasks = [_task(raw, f"{label}: tasks[{i}]", defaults) for i, raw in enumerate(raw_tasks)]
    seen: set[str] = set()
    for i, task in enumerate(tasks):
        if task.name in seen:
            raise TaskFileError(f"{label}: tasks[{i}].name: {task.name!r} is used twice; task names must be unique")
        seen.add(task.name)
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise TaskFileError(f"{label}: name: must be a non-empty string")
    description = data.get("description", "")
    return TaskFile(name, description if isinstance(description, str) else "", path, tasks, label=label,
                    scene=defaults["scene"], seed=defaults["seed"],
                    judges=_judges(raw_tasks, tasks, [f"{label}: tasks[{i}]" for i in range(len(tasks))]))


MAX_TASK_FILE_BYTES = 2_000_000
"""A task file is a few kB (the suites are under 20 kB); a bigger one is refused before it is read whole."""


def load_task_file(path: str | Path) -> TaskFile:
    """Read a task file (`.toml`, else JSON); every problem is one TaskFileError line naming the file."""
    from rvlab.filesize import FileTooLarge, read_at_most

    path = Path(path).expanduser()
    label = str(path)
    try:
        raw = read_at_most(path, MAX_TASK_FILE_BYTES)
    except FileTooLarge as exc:
        raise TaskFileError(f"{label}: {exc.size:,} bytes; a task file is at most {MAX_TASK_FILE_BYTES:,} bytes"
                            if exc.size is not None else
                            f"{label}: a task file is at most {MAX_TASK_FILE_BYTES:,} bytes") from None
    except FileNotFoundError:
        raise TaskFileError(f"{label}: no such task file") from None
    except OSError as exc:
        raise TaskFileError(f"{label}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise TaskFileError(f"{label}: not a text file (a task file is TOML or JSON, UTF-8)") from None
    return parse_task_data(_document(text, path.suffix.lower(), label), label, default_name=path.stem,
                           path=path.resolve())


def _document(text: str, suffix: str, label: str) -> Any:
    """A task file's text -> its data (JSON for `.json` or text that starts like a JSON task, else TOML),
    bounded in nesting depth (`rvlab.nesting`); every problem one TaskFileError naming the file. Blank text
    is an empty document (no tasks) in either format."""
    if not text.strip():
        return {}
    try:
        if suffix == ".json" or (suffix != ".toml" and text.lstrip().startswith(("{", "[{"))):
            try:
                return loads_json(text)
            except json.JSONDecodeError as exc:
                raise TaskFileError(f"{label}: invalid JSON at line {exc.lineno}: {exc.msg}") from None
        try:
            return loads_toml(text)
        except tomllib.TOMLDecodeError as exc:
            raise TaskFileError(f"{label}: invalid TOML: {exc}") from None
    except NestingError as exc:
        raise TaskFileError(f"{label}: {exc}") from None
