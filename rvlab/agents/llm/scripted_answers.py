"""The scripted stand-in's answer to each role's prompt: read the prompt's sections back, answer as a model must.

Separate from the backend class (rvlab.agents.llm.scripted: faults from the settings, dispatch by role,
accounting) and from the skill plans (rvlab.agents.llm.scripted_plans) because this is the reading of rendered
prompts: the curriculum's answer is the next ladder rung for the scene in the prompt (or a typed request's
checks), the planner's a fenced module from the task's plan, the critic's a verdict from the task's checks on
the before/after numbers, and the reflection's an analysis of what happened. Each needs the prompt's headings
(`## Scene`, `## Task`, ...) and names the template to keep when one is missing.
"""

from __future__ import annotations

import json
import re

from rvlab.agents import prompts
from rvlab.agents.ladder import next_rung
from rvlab.agents.llm.base import LLMError
from rvlab.agents.llm.scripted_code import Composer, skill_module
from rvlab.agents.llm.scripted_faults import fault_lines, inject_bug, inject_miss
from rvlab.agents.llm.scripted_plans import PLANS, plan_generic
from rvlab.agents.proposal import task_from_text
from rvlab.goals import vocabulary as ck
from rvlab.goals.phrases.requests import checks_from_request


def _section(text: str, prefix: str, role: str, required: bool = True) -> str:
    for key, body in prompts.sections(text).items():
        if key.startswith(prefix):
            return body
    if required:
        raise LLMError(f"scripted backend: the {role} prompt has no '## {prefix.capitalize()}...' section; it reads "
                       f"prompts rendered from prompts/{role}.txt, so a custom template must keep its headings")
    return ""


def _names_in(section: str) -> list[str]:
    """The task names a `- name: ...` list holds, in order, repeats kept (a task that failed twice)."""
    return [m.group(1) for m in re.finditer(r"^- ([a-z][a-z0-9_]*)", section, re.M)]


# ------------------------------------------------------------------------------------------ curriculum

def curriculum_answer(prompt: str) -> str:
    """A typed request's task from the phrase rules, else the next ladder rung the scene in the prompt hosts."""
    obs = prompts.parse_observation_text(_section(prompt, "scene", "curriculum"))
    completed = _names_in(_section(prompt, "completed", "curriculum", required=False))
    failed = _names_in(_section(prompt, "failed", "curriculum", required=False))
    problems = _section(prompt, "problems", "curriculum", required=False)
    rejected = set(re.findall(r'"name":\s*"([a-z][a-z0-9_]*)"', problems))
    request = _section(prompt, "request from", "curriculum", required=False)  # not "requests like this one"
    if request:
        text = request.split("\n")[0].strip()
        return json.dumps({"checks": checks_from_request(text, obs) or []})  # the request's reply: REQUEST_SCHEMA
    proposal = next_rung(obs, completed, failed, rejected)
    if proposal is not None:
        return json.dumps(proposal)
    # The ladder is done and a fixed script invents nothing: it says so in an answer the curriculum refuses,
    # so the run ends the way it does when a model has no valid new task.
    return json.dumps({"name": "", "description": "the scripted stand-in has no task beyond the ladder",
                       "success_criteria": "", "checks": [], "difficulty": 0, "required_skills": []})


# --------------------------------------------------------------------------------------------- planner

def planner_answer(prompt: str, faults: set[str]) -> str:
    """The task's registered plan (the generic one if it has none or it does not fit), as a fenced module."""
    task = task_from_text(_section(prompt, "task", "planner"))
    if task is None:
        raise LLMError("scripted backend: the planner prompt's '## Task' section has no 'Task: NAME (difficulty N)' line")
    obs = prompts.parse_observation_text(_section(prompt, "scene", "planner"))
    listed = dict(prompts.parse_skills_text(_section(prompt, "skills", "planner", required=False)))
    first_attempt = not _section(prompt, "previous attempts", "planner", required=False)
    comp = Composer(listed)
    plan = PLANS.get(task.name, plan_generic)
    try:
        name, description, tags, params, body = plan(task, obs, comp)
    except (KeyError, IndexError, StopIteration, AssertionError, TypeError):
        comp = Composer(listed)
        name, description, tags, params, body = plan_generic(task, obs, comp)
    faulty = params
    if "bug_first" in faults and first_attempt:
        faulty = inject_bug(faulty, obs)
    if "miss_first" in faults and first_attempt:
        faulty = inject_miss(faulty)
    code = skill_module(name, description, tags, params, fault_lines(params, faulty) + body, comp)
    return f"Skill `{name}` for task {task.name}:\n\n```python\n{code}```\n"


# ---------------------------------------------------------------------------------------------- critic

def critic_answer(prompt: str, faults: set[str]) -> str:
    """A JSON verdict: the task's checks on the Before/After numbers; without checks always a failure (the
    stand-in cannot read a task's words, so a critic-only skill is never stored as verified on its say)."""
    task = task_from_text(_section(prompt, "task", "critic"))
    pre = prompts.parse_observation_text(_section(prompt, "before", "critic"))
    post = prompts.parse_observation_text(_section(prompt, "after", "critic"))
    execution = _section(prompt, "execution", "critic", required=False)
    returned_true = bool(re.search(r"returned: True\b", execution))
    errored = "error:" in execution
    if task is not None and task.checks:
        results = ck.evaluate_all(task.checks, pre, post)
        failed = [r for r in results if not r.passed]
        success = not failed
        if failed:
            reasoning = f"{len(failed)} of {len(results)} conditions fail on the After positions: {failed[0].detail}"
        else:
            reasoning = "All conditions hold on the After positions: " + "; ".join(r.detail for r in results[:2])
        close = [r for r in results if isinstance(r.measured.get("error"), float) and r.measured.get("tol")
                 and r.measured["error"] > 0.7 * r.measured["tol"]]
        confidence = 0.9 if not close else 0.7
    else:  # a critic-only task: what it asks is in words, which a stand-in cannot read; never "verified"
        success, confidence = False, 0.0
        reasoning = (f"No checks given, and the scripted stand-in is not an LLM: it cannot judge a task from its "
                     f"description, so it never verifies one (the skill returned "
                     f"{'True' if returned_true else 'not True'} and {'raised' if errored else 'raised no'} error). "
                     "Give the task checks, or judge it with a model.")
        return json.dumps({"success": success, "reasoning": reasoning, "confidence": confidence})
    if "wrong_verdict" in faults and not success:
        success, confidence = True, 0.8
        reasoning = "The skill ran and the cubes look about right. (scripted fault: wrong_verdict)"
    return json.dumps({"success": success, "reasoning": reasoning, "confidence": confidence})


# ------------------------------------------------------------------------------------------ reflection

def reflection_answer(prompt: str) -> str:
    """A JSON reflection on what happened: validation problems, a runtime error, failed checks, or none."""
    happened = _section(prompt, "what happened", "reflection", required=False)
    failed = _section(prompt, "failed checks", "reflection", required=False)
    fixes: list[str] = []
    if "rejected before running" in happened:
        problems = [line[2:] for line in happened.splitlines() if line.startswith("- ")]
        first = problems[0] if problems else happened
        analysis = f"The code never ran: validation found {len(problems)} problem(s), first: {first}"
        root = first
        for p in problems:
            m = re.search(r"unknown object '([^']+)'; objects are (.+)$", p)
            if m:
                fixes.append(f"replace '{m.group(1)}' with the exact scene name (one of: {m.group(2)})")
            elif "unknown skill" in p:
                fixes.append("call only the skills listed under 'Skills you can call'")
            elif "has no keyword" in p:
                fixes.append("use the keyword names shown in the skill's signature")
            elif "syntax error" in p:
                fixes.append(f"fix the syntax: {p}")
            else:
                fixes.append(f"fix: {p}")
    elif "stopped by the person" in happened:
        analysis = "The person stopped the attempt before it finished; the code raised no error."
        root = "stopped by the person (not an error in the code)"
        fixes = ["do what the task asks in as few robot moves as possible",
                 "log each step, so a person watching can see the skill's progress"]
    elif "error:" in happened:
        error = re.search(r"error: (.*)", happened)
        text = error.group(1) if error else happened
        analysis = f"The skill raised an error while running: {text}"
        root = text
        fixes = [f"fix the line named in the error ({text})",
                 "use only the robot API methods and the object names from the prompt"]
    elif failed and failed not in ("(none)", "(not evaluated)"):
        first = failed.splitlines()[0].removeprefix("FAIL ").strip()
        analysis = f"The skill ran but the final state misses the task: {first}"
        root = f"a placement did not reach its target: {first}"
        fixes = ["pass the exact target coordinates from the task's checks to pick_and_place_cube",
                 "compute target_z from the supporting object's measured centre z plus half of both heights",
                 "check positions with robot.get_object_position before returning True"]
    else:
        analysis = "The skill returned without achieving the task and without an error."
        root = "run returned False or None"
        fixes = ["make every step's result decide the return value", "log measured positions to see which step failed"]
    return json.dumps({"analysis": analysis, "root_cause": root, "suggested_fixes": fixes[:4]})
