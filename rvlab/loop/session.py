"""Session wiring: one run's world, sandbox runner, skill library, LLM backend and run recorder, built from
settings around a `LearningLoop`, and released together.

Where the concrete collaborators are made (World, SandboxRunner, SkillLibrary, RunRecorder and the LLM
backend, imported lazily inside `build_session`); the steps see them only through `rvlab.loop.ports`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from rvlab.approval import ApprovalPolicy
from rvlab.config import Settings
from rvlab.loop.learning import LearningLoop
from rvlab.loop.plumbing import Emit

if TYPE_CHECKING:
    from rvlab.agents.llm.base import LLMBackend
    from rvlab.loop.ports import Library, Recorder, Runner, World


@dataclass
class Session:
    """Everything one run needs, built from settings; `close()` releases the simulator, worker and library."""

    settings: Settings
    loop: LearningLoop
    world: World
    runner: Runner
    library: Library
    llm: LLMBackend
    recorder: Recorder | None

    def close(self) -> None:
        world, runner = self.loop.world, self.loop.runner  # a given task in another scene replaced them
        closers = (runner.close, self.library.close, self.recorder.close if self.recorder is not None else None,
                   world.close)
        for closer in closers:
            if closer is not None:
                try:
                    closer()
                except Exception:
                    pass


def build_session(settings: Settings, emit: Emit, policy: ApprovalPolicy, *,
                  notify: Callable[[str], None] | None = None, record_run: bool = True,
                  frame_interval_s: float | None = None, run_dir: Path | None = None) -> Session:
    """Wire world, sandbox, library, LLM backend and run recorder for one session."""
    from rvlab.agents.llm import make_backend
    from rvlab.library.store import SkillLibrary
    from rvlab.loop.recorder import RunRecorder
    from rvlab.sandbox.runner import SandboxRunner
    from rvlab.sim.world import World

    say = notify or (lambda text: None)
    llm = make_backend(settings, say)
    library = SkillLibrary.from_settings(settings)
    world = runner = None
    try:
        world = World(settings.sim.scene, seed=settings.sim.seed, speed=settings.sim.speed,
                      realtime=settings.sim.realtime)
        runner = SandboxRunner(world, settings.sandbox, library)
        recorder = None
        if record_run:
            if run_dir is not None:
                recorder = RunRecorder(run_dir.parent, run_dir.name, resume=True)
            else:
                recorder = RunRecorder(settings.runs_dir)
            recorder.write_settings({"settings": settings.to_dict(), "backend": llm.name,
                                     "backend_description": llm.describe(), "scene": settings.sim.scene,
                                     "seed": settings.sim.seed})
    except Exception:
        for thing in (runner, library, world):
            if thing is not None:
                thing.close()
        raise
    loop = LearningLoop(settings, llm=llm, world=world, runner=runner, library=library, policy=policy, emit=emit,
                        recorder=recorder, frame_interval_s=frame_interval_s)
    loop.given = _given_tasks(settings, run_dir)

    def switch_world(scene: str, seed: int | None) -> None:
        """A world built for a given task (another scene or layout, or the same one anew): the sandbox runner and
        its warm worker stay (a worker holds no world: the runner hands it the world's API each attempt), as
        does the library."""
        new_world = World(scene, seed=seed, speed=settings.sim.speed, realtime=settings.sim.realtime)
        old_world = loop.world
        loop.runner.use_world(new_world)
        loop.world = session.world = new_world
        old_world.close()

    loop.switch_world = switch_world
    session = Session(settings, loop, world, runner, library, llm, recorder)
    return session


def _given_tasks(settings: Settings, run_dir: Path | None) -> list[Any] | None:
    """The tasks a person gave: a resumed run's own record first (the task file may have changed), else
    `loop.task_file`; None when the curriculum proposes."""
    from rvlab.tasks.taskfile import TaskSpec, load_task_file

    recorded = run_dir / "tasks.json" if run_dir is not None else None
    if recorded is not None and recorded.is_file():
        import json

        return [TaskSpec.from_dict(t) for t in json.loads(recorded.read_text(encoding="utf-8"))["tasks"]]
    if settings.loop.task_file:
        return load_task_file(settings.loop.task_file).tasks
    return None
