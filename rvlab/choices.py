"""Every closed set of values rvlab accepts, in one place: each a `Literal` type alias and the tuple of its values
(`typing.get_args` of the alias, so the two cannot drift apart).

Who reads them: the settings dataclasses annotate their fields with the aliases and `config.validate` checks
values against `SETTING_CHOICES`; the CLI's argparse `choices=`, the lab's Settings screen
(`tui.settings_fields`) and the verdict policy (`agents.critic.decide`) use the same tuples. A tuple's order is
the order messages list the values in (`llm.backend: 'gpt' is not one of auto, ollama, ...`).

Plain Python, no rvlab imports: the core, the CLI (which must start fast) and the TUI may all import it.
"""

from __future__ import annotations

from typing import Literal, get_args

# ---- llm ---------------------------------------------------------------------------------------------------

Role = Literal["curriculum", "planner", "critic", "reflection", "words"]
"""The agent roles: each has its `llm.roles.<role>` settings (model, temperature, max_tokens, stop). `words`
turns a person's request into checks (the request prompt): faithful, so nearly greedy, where the curriculum's own
proposals want variety."""
ROLES: tuple[Role, ...] = get_args(Role)

BackendName = Literal["ollama", "openai", "replay", "scripted"]
"""The backends that answer (`LLMBackend.name`, shown in every summary and log)."""
BACKEND_NAMES: tuple[BackendName, ...] = get_args(BackendName)

Backend = Literal["auto", BackendName]
"""`llm.backend` / `--llm`: a backend, or `auto` (Ollama when a server answers, else the scripted stand-in)."""
BACKENDS: tuple[Backend, ...] = get_args(Backend)

# ---- loop --------------------------------------------------------------------------------------------------

VerdictPolicy = Literal["checks_veto", "checks_only", "critic_only", "both_agree"]
"""`loop.verdict_policy`: how the checks and the LLM critic combine (see `rvlab.agents.critic`)."""
VERDICT_POLICIES: tuple[VerdictPolicy, ...] = get_args(VerdictPolicy)

SceneReset = Literal["per_attempt", "per_task", "carry_over"]
"""`loop.scene_reset`: when the scene is put back to its layout."""
SCENE_RESETS: tuple[SceneReset, ...] = get_args(SceneReset)

CurriculumSource = Literal["llm", "ladder"]
"""`loop.curriculum`: llm (the curriculum agent proposes) | ladder (the built-in task ladder, no LLM call)."""
CURRICULUM_SOURCES: tuple[CurriculumSource, ...] = get_args(CurriculumSource)

CurriculumExample = Literal["next_rung", "fixed"]
"""`loop.curriculum_example`: next_rung (the ladder's next task for this scene) | fixed."""
CURRICULUM_EXAMPLES: tuple[CurriculumExample, ...] = get_args(CurriculumExample)

CurriculumFallback = Literal["ladder", "skip"]
"""`loop.curriculum_fallback`: ladder (take the ladder's next task when every reply was invalid) | skip."""
CURRICULUM_FALLBACKS: tuple[CurriculumFallback, ...] = get_args(CurriculumFallback)

RequestExamples = Literal["fixed", "similar"]
REQUEST_EXAMPLES: tuple[RequestExamples, ...] = get_args(RequestExamples)
"""`loop.request_examples`: fixed (the request prompt's two examples) | similar (and the generated examples most
like the request, rvlab.agents.request_examples)."""

PlannerExample = Literal["calls", "matched", "fixed"]
"""`loop.planner_example`: calls (matched, cut to its calls where the sub-goals name every call, and run() alone
asked for) | matched (the few-shot example closest to the task, a whole module) | fixed (stack)."""
PLANNER_EXAMPLES: tuple[PlannerExample, ...] = get_args(PlannerExample)

ReflectionMode = Literal["always", "when_checks_fail"]
"""`loop.reflection`: when_checks_fail skips the reflection call when every check passed."""
REFLECTION_MODES: tuple[ReflectionMode, ...] = get_args(ReflectionMode)

ReuseMode = Literal["direct", "plan"]
"""`loop.reuse`: direct (a task whose sub-goals a verified library skill covers, all in one call or each in
order, is first tried with those calls as the code, with no planner call; a failure feeds a planned attempt) |
plan (the planner writes every attempt)."""
REUSE_MODES: tuple[ReuseMode, ...] = get_args(ReuseMode)

CriticMode = Literal["when_it_decides", "always", "when_unchecked"]
"""`loop.critic`: when_it_decides (the default) calls the LLM critic only where `loop.verdict_policy` lets its answer
change the verdict (`agents.critic.critic_decides`); when_unchecked only for tasks without checks; always on
every attempt (its verdict is then recorded beside the checks', for the disagreement figure)."""
CRITIC_MODES: tuple[CriticMode, ...] = get_args(CriticMode)

# ---- eval --------------------------------------------------------------------------------------------------

EvalEngine = Literal["local", "ray"]
"""`eval.engine` / `rvlab eval --engine`: local processes | one Ray task per run."""
EVAL_ENGINES: tuple[EvalEngine, ...] = get_args(EvalEngine)

# ---- the command line ----------------------------------------------------------------------------------

Shell = Literal["bash", "zsh", "fish"]
"""`rvlab completion SHELL`."""
SHELLS: tuple[Shell, ...] = get_args(Shell)

NameKind = Literal["skills", "scenes", "suites"]
"""`rvlab completion --names KIND`: the names the completion scripts ask for when Tab is pressed."""
NAME_KINDS: tuple[NameKind, ...] = get_args(NameKind)

# ---- the settings that take one of them ------------------------------------------------------------------

SETTING_CHOICES: dict[str, tuple[str, ...]] = {
    "llm.backend": BACKENDS,
    "loop.verdict_policy": VERDICT_POLICIES,
    "loop.scene_reset": SCENE_RESETS,
    "loop.curriculum_example": CURRICULUM_EXAMPLES,
    "loop.curriculum_fallback": CURRICULUM_FALLBACKS,
    "loop.curriculum": CURRICULUM_SOURCES,
    "loop.planner_example": PLANNER_EXAMPLES,
    "loop.request_examples": REQUEST_EXAMPLES,
    "loop.reflection": REFLECTION_MODES,
    "loop.critic": CRITIC_MODES,
    "loop.reuse": REUSE_MODES,
    "eval.engine": EVAL_ENGINES,
}
"""Dotted setting -> its allowed values, in the order `config.validate` checks them (the first bad one is named)."""

# ---- decisions at the approval points (rvlab.approval) -----------------------------------------------------

ProposalAction = Literal["approve", "regenerate", "skip", "stop"]
PROPOSAL_ACTIONS: tuple[ProposalAction, ...] = get_args(ProposalAction)

CodeAction = Literal["approve", "regenerate", "skip", "stop"]
CODE_ACTIONS: tuple[CodeAction, ...] = get_args(CodeAction)

VerdictAction = Literal["accept", "reject", "override", "retry", "stop", "ask_critic"]
"""ask_critic: a person asks the LLM critic's opinion of an attempt it was not asked about (`loop.critic`);
the verdict is judged again with it and shown for a decision."""
VERDICT_ACTIONS: tuple[VerdictAction, ...] = get_args(VerdictAction)

StoreAction = Literal["store", "skip"]
STORE_ACTIONS: tuple[StoreAction, ...] = get_args(StoreAction)


__all__ = [
    "BACKENDS", "BACKEND_NAMES", "CODE_ACTIONS", "CRITIC_MODES", "CURRICULUM_EXAMPLES", "CURRICULUM_FALLBACKS",
    "CURRICULUM_SOURCES", "EVAL_ENGINES", "NAME_KINDS", "PLANNER_EXAMPLES", "PROPOSAL_ACTIONS", "REQUEST_EXAMPLES", "REFLECTION_MODES", "REUSE_MODES", "ROLES",
    "SCENE_RESETS", "SETTING_CHOICES", "SHELLS", "STORE_ACTIONS", "VERDICT_ACTIONS", "VERDICT_POLICIES",
    "Backend", "BackendName", "CodeAction", "CriticMode", "CurriculumExample", "CurriculumFallback",
    "CurriculumSource", "EvalEngine", "NameKind", "PlannerExample", "ProposalAction", "RequestExamples", "ReflectionMode", "ReuseMode", "Role", "SceneReset",
    "Shell", "StoreAction", "VerdictAction", "VerdictPolicy",
]
