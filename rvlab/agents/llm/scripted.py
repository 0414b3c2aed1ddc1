"""The scripted backend: a deterministic offline stand-in for an LLM (for CI and trying rvlab with no server).

It is not an LLM and never claims to be: `name` is "scripted", every response names it as the model, and
its token counts are estimates (`extra["tokens_estimated"]`). It answers the same rendered prompts through
the same interface with the outputs a model must produce (a JSON task proposal, a fenced Python skill, a
JSON verdict, a JSON reflection), reading the task, scene and skills back out of the prompt text, so prompt
building, parsing, validation, retries and accounting are all exercised for real.

Curriculum: the reference ladder in order of difficulty (pick and place to a free spot, cube in box, stack
two, line of three, pyramid of three, row sorted by colour, L-shape, 2x2 square, staircase), with real
object names, free target positions computed from the scene in the prompt, and machine-checkable checks;
rungs the scene cannot host are skipped, failed rungs are revisited after the untried ones.
Planner: skills that compose `pick_and_place_cube` and reuse skills learned earlier in the run
(`arrange_cubes_in_line`, `stack_cubes`) when the prompt lists them, as a good LLM would.
Critic: evaluates the task's checks on the before/after numbers in its prompt (honestly).
Faults (`settings.llm.scripted_faults`): `miss_first` (each task's first attempt aims 4 cm off target: it
runs, the checks fail, reflection and retry run), `bug_first` (each task's first attempt misspells an object name,
so validation, reflection and retry run), `wrong_verdict` (the critic says success when the numbers say
failure, so disagreement handling runs).

This module is the backend itself (faults from the settings, dispatch by role, honest accounting); the rest is
cut by job: scripted_answers.py reads each role's prompt and answers it, scripted_plans.py holds the skill plan
registered against each ladder task (`PLANS`, `plans`, re-exported here), scripted_code.py the snippets and
composer the plans write code with, and scripted_faults.py the deliberate faults (`FAULTS`, re-exported here).
"""

from __future__ import annotations

import time
from typing import Any

from rvlab.agents import prompts
from rvlab.agents.llm.base import LLMError, LLMResponse, Message, TokenCallback
from rvlab.agents.llm.scripted_answers import critic_answer, curriculum_answer, planner_answer, reflection_answer
from rvlab.agents.llm.scripted_faults import FAULTS
from rvlab.agents.llm.scripted_plans import PLANS, plans
from rvlab.choices import ROLES

__all__ = ["FAULTS", "PLANS", "ScriptedBackend", "plans"]


class ScriptedBackend:
    """Implements `LLMBackend`; see the module docstring. `settings` may be None (no faults)."""

    name = "scripted"

    def __init__(self, settings: Any = None) -> None:
        raw = ""
        if settings is not None:
            llm = getattr(settings, "llm", settings)
            raw = getattr(llm, "scripted_faults", "") or ""
        self.faults = {f.strip() for f in raw.split(",") if f.strip()}
        unknown = self.faults - set(FAULTS)
        if unknown:
            raise LLMError(f"scripted backend: unknown fault(s) {', '.join(sorted(unknown))}; faults are "
                           f"{', '.join(FAULTS)}", fix="set llm.scripted_faults to a comma list of those")

    def describe(self) -> str:
        faults = f"; faults: {', '.join(sorted(self.faults))}" if self.faults else ""
        return f"scripted (deterministic offline stand-in, not an LLM; token counts estimated{faults})"

    def complete(self, role: str, messages: list[Message], *, temperature: float = 0.0, max_tokens: int = 0,
                 model: str = "", json_schema: dict[str, Any] | None = None,
                 on_token: TokenCallback | None = None) -> LLMResponse:
        start = time.perf_counter()
        prompt = "\n\n".join(m.content for m in messages)
        if role == "curriculum":
            text = curriculum_answer(prompt)
        elif role == "planner":
            text = planner_answer(prompt, self.faults)
        elif role == "critic":
            text = critic_answer(prompt, self.faults)
        elif role == "reflection":
            text = reflection_answer(prompt)
        elif role == "words":  # a person's request turned into checks: answered as the curriculum's prompt is
            text = curriculum_answer(prompt)
        else:
            raise LLMError(f"scripted backend: unknown role {role!r}; roles are {', '.join(ROLES)}")
        if on_token is not None:
            for line in text.splitlines(keepends=True):
                on_token(line)
        return LLMResponse(text=text, prompt_tokens=prompts.count_tokens(prompt),
                           completion_tokens=prompts.count_tokens(text), latency_s=time.perf_counter() - start,
                           model="scripted", backend=self.name,
                           extra={"tokens_estimated": True, "faults": sorted(self.faults)})
