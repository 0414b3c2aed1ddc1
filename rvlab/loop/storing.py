"""A verified skill into the library, the last step of a successful attempt: one skill per behaviour (a
library skill with other defaults is not stored again), a generic name and description, the policy's
review, the provenance, and the code kept in the run directory before the store so a refused store loses
nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

from rvlab import events as ev
from rvlab.agents import naming
from rvlab.agents.curriculum import TaskProposal
from rvlab.agents.ladder_fixtures import too_wide
from rvlab.agents.prompts import SkillInfo
from rvlab.agents.subgoals import Decomposition
from rvlab.goals import vocabulary
from rvlab.loop.run_state import TaskStats

if TYPE_CHECKING:
    from rvlab.agents.planner import PlannedSkill
    from rvlab.loop.plumbing import LoopContext


CRITIC_ONLY_NOT_STORED = ("judged by the LLM critic alone (no checks): not stored as verified "
                          "(loop.store_critic_only = false)")
"""A critic-only success is a small model's word, which cannot tell success from failure (issue 29): counted
apart in the summary and the report, and by default kept out of the library."""

def _pushed(moved: Sequence[str], objects: Mapping[str, Any]) -> list[str]:
    """The moved objects too wide for the open fingers: pushed, never picked (the name and `learned_moves` say so)."""
    return [o for o in moved if o in objects and too_wide(objects[o])]


class Storer:
    """The storing stage: handed the loop's context; `store` and `solved_by_reuse` record their outcome in the
    task's `TaskStats` (skill, same_as, calls_learned, unstored), the figures the summary reads."""

    def __init__(self, ctx: LoopContext, run_id: str) -> None:
        self.ctx, self.run_id = ctx, run_id

    def store(self, proposal: TaskProposal, planned: PlannedSkill, code: str, verdict: dict[str, Any],
              stats: TaskStats, generic_name: bool = False, decomposition: Decomposition | None = None) -> None:
        """The verified skill into the library, unless it is a library skill again or a person declines.
        `generic_name`: store it under the name derived from what it does (rvlab.agents.naming), not its own.
        `decomposition`: the task's sub-goals, whose computed targets the store keeps (`learned_moves`)."""
        ctx = self.ctx
        library = ctx.library_summary()  # one listing serves the learned calls and the naming
        stats.calls_learned = self.learned_calls(code, library)
        if self.same_as_library_skill(code, stats):
            return
        if not ctx.settings.loop.store:
            ctx.emit(ev.Notice(ctx.task_id, ctx.attempt, "info", "verified; not stored (loop.store = false)"))
            return
        if not proposal.checks and not ctx.settings.loop.store_critic_only:  # the critic's word alone
            ctx.emit(ev.Notice(ctx.task_id, ctx.attempt, "warning", CRITIC_ONLY_NOT_STORED))
            ctx.record.store_decision(ctx.task_id, ctx.attempt, {"decision": "not_stored", "critic_only": True,
                                                                 "reason": CRITIC_ONLY_NOT_STORED})
            return
        naming_decision = self.name_for(proposal, planned, code, library, generic_name)
        ctx.set_state("awaiting_store", "store the verified skill (name and description editable)")
        decision = ctx.policy.review_store(ctx.task_id, naming_decision.name, naming_decision.description)
        if decision.action != "store":
            return
        ctx.set_state("storing", f"storing {decision.name or naming_decision.name}")
        source = naming.set_metadata(code, decision.name or naming_decision.name,
                                     decision.description or naming_decision.description, decision.tags or None)
        critic = verdict.get("critic") or {}
        extra: dict[str, Any] = {"run_id": self.run_id, "task_description": proposal.description,
                                 "learned_task": proposal.to_dict(), "learned_moves": self.learned_moves(proposal, decomposition)}
        if (decision.name or naming_decision.name) != planned.name or naming_decision.redescribed:
            extra.update({"proposed_name": planned.name, "proposed_description": planned.description,
                          "renamed_because": naming_decision.renamed})
        provenance = {"source": "learned", "task": proposal.name,
                      "verdict": "success" if verdict["success"] else "failure",
                      "confidence": critic.get("confidence"), "checks": verdict.get("checks", []),
                      "scene": ctx.settings.sim.scene, "seed": ctx.settings.sim.seed,
                      "model": ctx.models().get("planner"), "backend": ctx.llm.name, "extra": extra}
        # the skill exactly as stored: what `skills doctor` restores from, and kept if the store fails
        kept = ctx.record.kept_skill(ctx.task_id, ctx.attempt, source)
        try:
            record = ctx.library.add(source, provenance)
        except Exception as exc:
            from rvlab.loop.recorder import unstored_line

            stats.unstored = unstored_line(exc, kept, ctx.library.root, ctx.settings.sim.scene,
                                           ctx.settings.sim.seed)
            ctx.emit(ev.Notice(ctx.task_id, ctx.attempt, "error", stats.unstored))
            return
        stats.skill = record.ref
        if naming_decision.replaced_given_name:
            ctx.emit(ev.Notice(ctx.task_id, ctx.attempt, "info",
                               f"stored as {record.name!r}: {naming_decision.renamed} (kept in its provenance)"))
        ctx.emit(ev.SkillStored(ctx.task_id, ctx.attempt, record.name, record.version))

    def learned_calls(self, code: str, library: Sequence[Any]) -> list[str]:
        """The learned library skills the verified code calls, stored or not: the library at work even when
        nothing is stored (`--no-store`, a frozen library under evaluation). `library`: its records, listed once
        per store."""
        from rvlab.skillcode import CodeUnparsable, parse_code

        try:
            called = parse_code(code).called
        except CodeUnparsable:
            return []
        learned = {r.name for r in library if r.provenance.source == "learned"}
        return [name for name in dict.fromkeys(called) if name in learned]

    def same_as_library_skill(self, code: str, stats: TaskStats) -> bool:
        """One skill per behaviour (rvlab.library.sameness): a verified skill that is a library skill with other
        defaults is not stored; the task counts as solved by that skill, and the decision is recorded."""
        ctx = self.ctx
        from rvlab.library.sameness import same_behaviour

        try:
            same = same_behaviour(ctx.library, code)
        except Exception:  # a library that cannot be read is reported when storing; no match then
            return False
        if same is None:
            return False
        stats.skill, stats.same_as = same.ref, same.ref
        reason = (f"verified; not stored: it does what {same.ref} does (same calls and parameters, only the defaults "
                  f"differ), so the task counts as solved by {same.ref}")
        ctx.emit(ev.Notice(ctx.task_id, ctx.attempt, "info", reason))
        ctx.record.store_decision(ctx.task_id, ctx.attempt,
                                   {"decision": "not_stored", "same_as": same.ref, "reason": reason})
        return True

    def solved_by_reuse(self, ref: str, stats: TaskStats) -> None:
        """A verified direct-reuse attempt of one call: the task is solved by that library skill again, with this
        task's arguments, so nothing is stored (one skill per behaviour) and the decision is recorded."""
        ctx = self.ctx
        stats.skill, stats.same_as = ref, ref
        stats.calls_learned = [ref.rsplit("@", 1)[0]]
        reason = f"verified by direct reuse of {ref} (no planner call); not stored: the task counts as solved by {ref}"
        ctx.emit(ev.Notice(ctx.task_id, ctx.attempt, "info", reason))
        ctx.record.store_decision(ctx.task_id, ctx.attempt,
                                   {"decision": "not_stored", "same_as": ref, "reused": ref, "reason": reason})

    def learned_moves(self, proposal: TaskProposal, decomposition: Decomposition | None = None) -> dict[str, Any]:
        """What a later decomposition must know of how the task was done that its checks do not say: the moved
        objects too wide to grasp, so pushed (a push skill covers no pick-and-place: learned on the wide block
        by near_xy, it was offered to set a cube into a drawer and pushed it along the table), the kind of
        each fixture its checks name (a learned carry covers moves of the same kind of fixture only), and the
        centre the solver computed for each object placed (`placed`): a default at that spot is the placement's
        target, which a later task of the same kind re-targets (`skill_cover.cover_task`), though no check
        names it (a spot inside a drawer that stands elsewhere on another layout)."""
        obs = self.ctx.world.observation()
        objects = obs.get("objects") or {}
        out: dict[str, Any] = {
            "pushed": _pushed(vocabulary.moved_objects(proposal.checks), objects),
            "fixture_kinds": {n: str(f.get("kind", "")) for n, f in (obs.get("articulated") or {}).items()}}
        if decomposition is not None and decomposition.subgoals:
            out["placed"] = {s.obj: list(s.target) for s in decomposition.subgoals}
        return out

    @staticmethod
    def _learned_calls(planned: PlannedSkill, library: Sequence[Any]) -> list[str]:
        """The learned skills `planned` calls, in call order (what tells two composites of the same checks apart)."""
        learned = {r.name for r in library if getattr(getattr(r, "provenance", None), "source", None) == "learned"}
        return [c for c in dict.fromkeys(planned.calls) if c in learned]

    def name_for(self, proposal: TaskProposal, planned: PlannedSkill, code: str,
                 library: Sequence[Any], generic_name: bool = False) -> naming.NamingDecision:
        """The generic name and description the skill is stored under (rvlab.library.naming)."""
        ctx = self.ctx
        obs = ctx.world.observation()
        objects = obs.get("objects") or {}
        existing: dict[str, list[str] | None] = {}
        for record in library:
            info = SkillInfo.from_any(record)
            existing[info.name] = None if info.accepts_any_kwargs else list(info.params)
        kinds = [str(c.get("check")) for c in proposal.checks]
        moved = vocabulary.moved_objects(proposal.checks)
        shapes = {n: str(o.get("shape", "box")) for n, o in objects.items()}
        pushed = _pushed(moved, objects)
        name = naming.derived_name(kinds, moved, shapes, self._learned_calls(planned, library), pushed) \
            if generic_name else planned.name
        return naming.decide_naming(
            name, planned.description, params=naming.run_keywords(code), calls=list(planned.calls),
            check_kinds=kinds, moved=moved, shapes=shapes,
            object_names=list(objects),
            colours=sorted({str(o.get("color")) for o in objects.values() if o.get("color")}),
            task_name=proposal.name, existing_params=existing, pushed=pushed)
