"""Where a task comes from, the first step of the cycle: the curriculum (the built-in ladder, else the LLM
with novelty judged by meaning), or the next task a person gave, put in its own scene and layout with its
checks derived and announced before anything runs.
"""

from __future__ import annotations

from rvlab import events as ev
from rvlab.agents.curriculum import TaskProposal, ladder_done
from rvlab.loop.plumbing import LoopBase
from rvlab.loop.run_state import TaskStats


class ProposingSteps(LoopBase):
    def _propose(self, stats: TaskStats, request: str = "") -> TaskProposal | None:
        if self.given is not None:
            return self._given_task(stats)
        obs = self.world.observation()
        if self.settings.loop.curriculum == "ladder" and not request:
            # The built-in ladder instead of an LLM curriculum (a lever for small models: no tokens spent on
            # choosing tasks); labelled `source: ladder` in every proposal.
            from rvlab.agents.curriculum import ladder_proposal

            self._state("proposing", "taking the next task of the built-in ladder (loop.curriculum = ladder)")
            proposal = ladder_proposal(obs, self.memory.completed, self.memory.failed)
            if proposal is not None:
                return proposal
            self.emit(ev.Notice(self._task_id, 0, "info", "the ladder is done for this scene: the curriculum now "
                                "proposes tasks that build on the library"))
        self._state("proposing", "asking the curriculum for the next task")
        # with loop.curriculum = ladder, getting here without a request means the ladder has just run out
        past_ladder = not request and (self.settings.loop.curriculum == "ladder" or
                                       ladder_done(obs, self.memory.completed, self.memory.failed))
        result = self.curriculum.propose(obs, self._library_summary(), self.memory.completed, self.memory.failed,
                                         request=request, on_token=self._token("curriculum"),
                                         similar=None if request else self._most_similar_completed,
                                         min_difficulty=0 if request else self.memory.hardest(),
                                         fallback=not past_ladder)
        for call in result.calls:
            self._called(stats, call)
        if result.proposal is None:
            self.emit(ev.Notice(self._task_id, 0, "warning", "the curriculum gave no valid new task: " +
                                "; ".join(result.problems[:3])))
        elif result.fallback:
            self.emit(ev.Notice(self._task_id, 0, "warning", f"every curriculum reply was invalid "
                                f"({'; '.join(result.problems[:2])}); using the ladder's next task "
                                f"{result.proposal.name!r} instead (loop.curriculum_fallback)"))
        return result.proposal

    def _given_task(self, stats: TaskStats) -> TaskProposal | None:
        """The next task from a person: its scene, then its checks (given, phrase rules or the LLM), shown
        before anything runs; a task whose checks do not fit the scene fails here with the problems named."""
        from rvlab.tasks.given import ORIGIN_WORDS, describe_checks, prepare

        assert self.given is not None
        spec = self.given[self._task_id]
        self._enter_scene(spec.scene, spec.seed)
        stats.name, stats.scene, stats.seed = spec.name, self.settings.sim.scene, self.settings.sim.seed
        self._state("proposing", f"preparing the given task {spec.name!r}")
        source = "suite" if self.settings.loop.task_file else "user"
        prepared = prepare(spec, self.world.observation(), llm=self.llm, settings=self.settings,
                           library=self._library_summary(), source=source, on_token=self._token("curriculum"))
        for call in prepared.calls:
            self._called(stats, call)
        stats.checks_origin = prepared.checks_origin
        if prepared.proposal is None:
            stats.ended, stats.failure = "invalid_task", "; ".join(prepared.problems[:3])
            self.emit(ev.Notice(self._task_id, 0, "error", f"task {spec.name!r} cannot run in scene "
                                f"{self.settings.sim.scene}: {stats.failure}"))
            return None
        stats.critic_only = prepared.critic_only
        origin = ORIGIN_WORDS[prepared.checks_origin]
        if prepared.critic_only:
            why = f" ({'; '.join(prepared.problems[:2])})" if prepared.problems else ""
            self.emit(ev.Notice(self._task_id, 0, "warning", f"task {spec.name!r} has no programmatic checks{why}: "
                                "critic-only, judged by the LLM critic alone"))
        else:
            self.emit(ev.Notice(self._task_id, 0, "info", f"checks {origin}: "
                                f"{describe_checks(prepared.proposal.checks)}"))
        return prepared.proposal

    def _enter_scene(self, scene: str | None, seed: int | None) -> None:
        """Put the world in the task's scene and layout (a given task may name either)."""
        scene = scene or self.home_scene[0]
        seed = seed if seed is not None else self.home_scene[1]
        if scene == self.settings.sim.scene and seed == self.settings.sim.seed:
            return
        if scene != self.settings.sim.scene:
            if self.switch_world is None:
                raise RuntimeError("this loop cannot change scenes (no switch_world)")
            self.switch_world(scene, seed)
        else:
            self.world.relayout(seed)
        self.settings.sim.scene, self.settings.sim.seed = scene, seed
        self.emit(ev.Notice(self._task_id, 0, "info", f"scene {scene}, seed {seed}"))
        self._frame()

    def _most_similar_completed(self, description: str) -> tuple[str, float]:
        """The completed task whose description is closest in meaning (the library's embedder): novelty is
        judged by what a task asks, not by its name."""
        done = [t for t in self.memory.completed_tasks if t.get("description")]
        if not done:
            return "", 0.0
        try:
            embedder = self.library.embedder
            query = embedder.embed_one(description)
            vectors = [embedder.embed_one(str(t["description"])) for t in done]  # cached: asked again each re-ask
        except Exception as exc:  # novelty is then judged by name only; say so once per proposal
            self.emit(ev.Notice(self._task_id, 0, "warning", f"novelty by meaning unavailable: {exc}"))
            return "", 0.0
        scores = [sum(a * b for a, b in zip(query, v)) for v in vectors]  # unit vectors: cosine similarity
        best = max(range(len(done)), key=lambda i: scores[i])
        return str(done[best]["name"]), float(scores[best])
