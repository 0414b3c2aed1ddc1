"""`rvlab exec SKILL.py`: run one skill file in the sandbox against a fresh scene.

Exit status: 0 when the run is ok, 1 when the skill failed in any way (the JSON says how), 2 for usage errors
(missing file, bad --kwargs, unknown scene). Whatever the file contains, this process neither crashes nor hangs:
the file is only ever read as text and handed to the sandbox.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rvlab.config import Settings
from rvlab.filesize import FileTooLarge, read_at_most
from rvlab.nesting import NestingError, loads_json
from rvlab.sandbox.policy import MAX_SOURCE_BYTES, MAX_SOURCE_CHARS
from rvlab.sandbox.result import ExecutionResult
from rvlab.sandbox.sources import SkillSource
from rvlab.textsafe import terminal_text


SkillsFor = Callable[[Settings], SkillSource]
"""What `skills.call` sees in a run, made from the settings when the run starts."""


def _usage(message: str) -> Exception:
    from rvlab.usage import UsageError

    return UsageError(message)


def read_skill_bytes(path: str) -> bytes:
    """A skill file's bytes, refused as a usage error (exit 2) when missing, unreadable or bigger than any skill
    can be, before more than that is read."""
    file = Path(path)
    if not file.is_file():
        raise _usage(f"{path}: no such file")
    try:
        return read_at_most(file, MAX_SOURCE_BYTES)
    except FileTooLarge as exc:
        size = f"{exc.size:,} bytes" if exc.size is not None else "too long"
        raise _usage(f"{path}: {size}; a skill is at most {MAX_SOURCE_CHARS:,} characters") from None
    except OSError as exc:
        raise _usage(f"{path}: cannot read: {exc.strerror or exc}") from None


def read_skill_file(path: str) -> str:
    """`rvlab exec`'s view of a skill file: any bytes, decoded leniently (see below)."""
    data = read_skill_bytes(path)
    # undecodable bytes become U+FFFD and then a compile error with a line number, never a crash here
    return data.decode("utf-8", errors="replace")


def parse_kwargs(text: str | None) -> dict[str, Any]:
    try:
        value = loads_json(text or "{}")
    except NestingError as exc:
        raise _usage(f"--kwargs: {exc}") from None
    except ValueError as exc:
        raise _usage(f"--kwargs: not valid JSON ({exc}); example: --kwargs '{{\"cube_name\": \"cube_red\"}}'") from None
    if not isinstance(value, dict):
        raise _usage("--kwargs: must be a JSON object of keyword arguments, e.g. '{\"height\": 0.1}'")
    return value


def _json_safe(value: Any) -> Any:
    """Strict JSON for --json output (NaN/inf become strings; the skill may return anything)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def skill_label(source: str, path: str) -> str:
    """The skill's SKILL_METADATA name, else its file name (`my_skill.py` -> my_skill), else 'skill'; each only
    when it is a skill name (`rvlab.skillcode.SKILL_NAME_RE`)."""
    from rvlab.sandbox.policy import skill_name_of
    from rvlab.skillcode import valid_skill_name

    stem = Path(path).stem
    return skill_name_of(source, default=stem if valid_skill_name(stem) else "skill")


def exec_skill(source: str, kwargs: dict[str, Any], settings: Settings, scene: str, seed: int | None,
               timeout_s: float | None, skill_name: str | None = None,
               skills_for: SkillsFor | None = None) -> ExecutionResult:
    """Fresh world, `skills_for(settings)` behind skills.call (the repository's seed skills without it), one
    sandboxed run. The caller says where skills come from: the sandbox is below the library and never opens
    it (`rvlab exec` hands it the library: `rvlab.library.commands.cmd_exec`). It is asked once the scene
    has loaded, so a usage error touches no library."""
    from rvlab.sandbox.runner import SandboxRunner
    from rvlab.sandbox.sources import DirectorySkillSource, seed_skills_dir
    from rvlab.sim.scene import SceneError, load_scene
    from rvlab.sim.world import World

    try:
        spec = load_scene(scene, seed)
    except SceneError as exc:
        raise _usage(str(exc)) from None
    world = World(spec, seed=seed, speed=settings.sim.speed)
    skills = skills_for(settings) if skills_for is not None else DirectorySkillSource(seed_skills_dir())
    try:
        with SandboxRunner(world, settings.sandbox, skills, warm=False) as runner:
            return runner.run(source, kwargs, skill_name, timeout_s=timeout_s)
    finally:
        close = getattr(skills, "close", None)
        if callable(close):
            try:
                close()
            except Exception:  # noqa: BLE001
                pass
        world.close()


def format_summary(result: ExecutionResult, path: str) -> str:
    state = "ok" if result.ok else ("failed" if result.ended == "returned" else result.ended)
    lines = [f"{path}: skill {result.skill!r} {state} (ended: {result.ended}, returned {result.returned!r}) "
             f"in {result.sim_time_s:.2f} s simulated / {result.wall_time_s:.2f} s wall, {result.calls} robot calls"]
    if result.error is not None:
        lines.append(f"error: {result.error.summary()}")
    if result.restored and result.ended == "compile_error":
        lines.append("nothing ran: the world is as it was")
    elif result.restored:
        lines.append("the world was restored to its state before the attempt")
    if result.logs:
        lines.append("log:")
        lines.extend(f"  {line}" for line in result.logs)
    return "\n".join(lines)


def cmd_exec(args: argparse.Namespace, settings: Settings, skills_for: SkillsFor | None = None) -> int:
    """`rvlab exec SKILL.py`; `skills_for` as in `exec_skill` (the CLI's handler, `rvlab.library.commands.cmd_exec`,
    passes the library)."""
    source = read_skill_file(args.file)
    kwargs = parse_kwargs(getattr(args, "kwargs", "{}"))
    timeout = getattr(args, "timeout", None)
    if timeout is not None and not (timeout > 0 and math.isfinite(timeout)):
        raise _usage("--timeout: must be a positive number of seconds")
    scene = getattr(args, "scene", None) or settings.sim.scene
    seed = args.seed if getattr(args, "seed", None) is not None else settings.sim.seed
    result = exec_skill(source, kwargs, settings, scene, seed, timeout, skill_name=skill_label(source, args.file),
                        skills_for=skills_for)
    if getattr(args, "json", False):
        print(json.dumps(_json_safe(result.to_dict())))
    else:
        print(terminal_text(format_summary(result, args.file)))  # the skill's logs and errors: escaped
    return 0 if result.ok else 1
