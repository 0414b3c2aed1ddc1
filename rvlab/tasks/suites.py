"""Held-out task suites: task files under `scenes/suites/` (beside the scenes they run in).

A suite is data for measuring what a learned library is worth on tasks nobody tuned for; no prompt, example
or rule may name one of its tasks (a test greps for that).
"""

from __future__ import annotations

from pathlib import Path

from rvlab.config import SCENES_DIR
from rvlab.tasks.taskfile import JUDGE_KEY, TaskFile, TaskFileError, load_task_file


def suites_dir() -> Path:
    return SCENES_DIR / "suites"


def list_suites(directory: Path | None = None) -> list[TaskFile]:
    directory = directory or suites_dir()
    return [load_task_file(p) for p in sorted(directory.glob("*.toml"))] if directory.is_dir() else []


def resolve_suite(name_or_path: str | Path, directory: Path | None = None) -> Path:
    """A suite name (`scenes/suites/NAME.toml`) or a task file's path -> its path."""
    directory = directory or suites_dir()
    text = str(name_or_path)
    candidate = Path(text).expanduser()
    if candidate.suffix or "/" in text or candidate.is_file():
        if candidate.is_file():
            return candidate.resolve()
        raise TaskFileError(f"{text}: no such suite file")
    path = directory / f"{text}.toml"
    if path.is_file():
        return path.resolve()
    known = ", ".join(sorted(p.stem for p in directory.glob("*.toml"))) if directory.is_dir() else ""
    raise TaskFileError(f"unknown suite {text!r}; suites are: {known or '(none)'} (or give a task file's path)")


def check_judges(task_file: TaskFile, default_scene: str) -> None:
    """Every hidden judge (`judge = [...]`) validates against its task's scene, else one TaskFileError naming the
    file, the task and the problem: found when an evaluation starts, not after every run has been paid for
    (rvlab.runs.meant would have to say "cannot say" for each). Scenes are already known to exist here."""
    from rvlab.goals.vocabulary import validate_checks
    from rvlab.sim.scene import load_scene

    names: dict[str, list[str]] = {}
    for i, task in enumerate(task_file.tasks):
        judge = task_file.judges.get(task.name)
        if judge is None:
            continue
        scene = task.scene or task_file.scene or default_scene
        if scene not in names:
            spec = load_scene(scene)
            names[scene] = [o.name for o in spec.objects] + (["box"] if spec.box is not None else [])
        _, problems = validate_checks(judge, names[scene])
        if problems:
            raise TaskFileError(f"{task_file.where(i)}.{JUDGE_KEY}: {problems[0]}")
