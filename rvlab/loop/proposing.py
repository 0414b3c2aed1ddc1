"""Where a task comes from, the first step of the cycle: the curriculum (the built-in ladder, else the LLM
with novelty judged by meaning), or the next task a person gave, put in its own scene and layout with its
checks derived and announced before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

from rvlab import events as ev
from rvlab.agents.curriculum import TaskProposal, ladder_done
from rvlab.loop.run_state import CurriculumMemory, TaskStats

if TYPE_CHECKING:
    from rvlab.agents.curriculum import Curriculum
    from rvlab.loop.plumbing import LoopContext


@dataclass(frozen=True)
class SceneHome:
    """Where a given task runs when it names no scene or seed (the session's own), and how the session puts the
    loop in another scene (`build_session` rebuilds the world and runner; None: this loop cannot)."""

    home: tuple[str, int | None]
    switch: Callable[[str, int | None], None] | None


class Proposer:
    """The proposing stage: handed the loop's context and the curriculum; each call is handed what the
    curriculum remembers and, for a person's task, its spec and the session's scene."""

    def __init__(self, ctx: LoopContext, curriculum: Curriculum) -> None:
        self.ctx, self.curriculum = ctx, curriculum
        self._entered = False  # a given task has entered the world (the next one gets a world of its own)

    def propose(self, stats: TaskStats, memory: CurriculumMemory, spec: Any = None, scenes: SceneHome | None = None,
                request: str = "") -> TaskProposal | None:
        """The next task: `spec`, a person's task (given with `scenes`), else the curriculum's."""
        if spec is not None:
            assert scenes is not None
            return self._given_task(spec, stats, scenes)
        obs = self.ctx.world.observation()
        if self.ctx.settings.loop.curriculum == "ladder" and not request:
            # The built-in ladder instead of an LLM curriculum (a lever for small models: no tokens spent on
            # choosing tasks); labelled `source: ladder` in every proposal.
            from rvlab.agents.curriculum import ladder_proposal

            self.ctx.set_state("proposing", "taking the next task of the built-in ladder (loop.curriculum = ladder)")
            proposal = ladder_proposal(obs, memory.completed, memory.failed)
            if proposal is not None:
                return proposal
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "info", "the ladder is done for this scene: the curriculum "
                                    "now proposes tasks that build on the library"))
        self.ctx.set_state("proposing", "asking the curriculum for the next task")
        # with loop.curriculum = ladder, getting here without a request means the ladder has just run out
        past_ladder = not request and (self.ctx.settings.loop.curriculum == "ladder" or
                                       ladder_done(obs, memory.completed, memory.failed))
        result = self.curriculum.propose(obs, self.ctx.library_summary(), memory.completed, memory.failed,
                                         request=request, on_token=self.ctx.token("curriculum"),
                                         similar=None if request else
                                         lambda text: self._most_similar_completed(text, memory),
                                         min_difficulty=0 if request else memory.hardest(),
                                         fallback=not past_ladder)
        for call in result.calls:
            self.ctx.called(stats, call)
        if result.proposal is None:
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "warning", "the curriculum gave no valid new task: " +
                                    "; ".join(result.problems[:3])))
        elif result.fallback:
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "warning", f"every curriculum reply was invalid "
                                    f"({'; '.join(result.problems[:2])}); using the ladder's next task "
                                    f"{result.proposal.name!r} instead (loop.curriculum_fallback)"))
        return result.proposal

    def _given_task(self, spec: Any, stats: TaskStats, scenes: SceneHome) -> TaskProposal | None:
        """The next task from a person: its scene, then its checks (given, phrase rules or the LLM), shown
        before anything runs; a task whose checks do not fit the scene fails here with the problems named."""
        from rvlab.tasks.given import ORIGIN_WORDS, describe_checks, prepare

        self.enter_scene(spec.scene, spec.seed, scenes)
        stats.name, stats.scene, stats.seed = spec.name, self.ctx.settings.sim.scene, self.ctx.settings.sim.seed
        self.ctx.set_state("proposing", f"preparing the given task {spec.name!r}")
        source = "suite" if self.ctx.settings.loop.task_file else "user"
        prepared = prepare(spec, self.ctx.world.observation(), llm=self.ctx.llm, settings=self.ctx.settings,
                           library=self.ctx.library_summary(), source=source, on_token=self.ctx.token("curriculum"))
        for call in prepared.calls:
            self.ctx.called(stats, call)
        stats.checks_origin = prepared.checks_origin
        if prepared.proposal is None:
            stats.ended, stats.failure = "invalid_task", "; ".join(prepared.problems[:3])
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "error", f"task {spec.name!r} cannot run in scene "
                                    f"{self.ctx.settings.sim.scene}: {stats.failure}"))
            return None
        stats.critic_only = prepared.critic_only
        origin = ORIGIN_WORDS[prepared.checks_origin]
        if prepared.critic_only:
            why = f" ({'; '.join(prepared.problems[:2])})" if prepared.problems else ""
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "warning", f"task {spec.name!r} has no programmatic "
                                    f"checks{why}: "
                                    "critic-only, judged by the LLM critic alone"))
        else:
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "info", f"checks {origin}: "
                                    f"{describe_checks(prepared.proposal.checks)}"))
        for picked in prepared.selected:  # each referring phrase or selector as resolved, as the dry run shows it
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "info", f"selected: {picked}"))
        return prepared.proposal

    def enter_scene(self, scene: str | None, seed: int | None, scenes: SceneHome) -> None:
        """Put the world in the task's scene and layout (a given task may name either), in a world built for it
        where the session can build one. Why a new world and not a relayout: Bullet keeps state a restore cannot
        reset (rvlab.sim.world.World.restore), so in a reused world a task's physics depends on the tasks run
        before it; a suite's task must give the same result whatever ran before it (both conditions of a
        comparison, a resumed run, a suite with a task left out)."""
        scene = scene or scenes.home[0]
        seed = seed if seed is not None else scenes.home[1]
        same = scene == self.ctx.settings.sim.scene and seed == self.ctx.settings.sim.seed
        first, self._entered = not self._entered, True
        if same and first:  # the session's own world, built for this layout and not yet run: as good as new
            return
        if scenes.switch is not None:
            scenes.switch(scene, seed)
        elif same:
            return
        elif scene != self.ctx.settings.sim.scene:
            raise RuntimeError("this loop cannot change scenes (no switch_world)")
        else:
            self.ctx.world.relayout(seed)
        self.ctx.settings.sim.scene, self.ctx.settings.sim.seed = scene, seed
        self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "info", f"scene {scene}, seed {seed}"))
        self.ctx.frame()

    def _most_similar_completed(self, description: str, memory: CurriculumMemory) -> tuple[str, float]:
        """The completed task whose description is closest in meaning (the library's embedder): novelty is
        judged by what a task asks, not by its name."""
        done = [t for t in memory.completed_tasks if t.get("description")]
        if not done:
            return "", 0.0
        try:
            embedder = self.ctx.library.embedder
            query = embedder.embed_one(description)
            vectors = [embedder.embed_one(str(t["description"])) for t in done]  # cached: asked again each re-ask
        except Exception as exc:  # novelty is then judged by name only; say so once per proposal
            self.ctx.emit(ev.Notice(self.ctx.task_id, 0, "warning", f"novelty by meaning unavailable: {exc}"))
            return "", 0.0
        scores = [sum(a * b for a, b in zip(query, v)) for v in vectors]  # unit vectors: cosine similarity
        best = max(range(len(done)), key=lambda i: scores[i])
        return str(done[best]["name"]), float(scores[best])
