"""The predicate registry: one registered class per predicate of the goal vocabulary (ManiSkill's registered
tasks are the model).

Why one class each: a predicate's meaning used to be spread over the critic, the decomposition, the repair
and the curriculum. Each class owns all of it: its arguments (`args`, from which validation, defaults,
the prompt vocabulary and the JSON schema follow), the extra validation its arguments need, `evaluate(pre,
post)` (a named result with the measured numbers, measured by rvlab.goals.geometry), which objects it moves and
which it keeps, where it puts them to rest, which objects it involves, and the constraint it puts on the final
state declared as data (rvlab.goals.constraints), which the solver reads without knowing the predicate.
`tightened` is the same check with margins, which the solver plans against so the robot's millimetres do not
decide the outcome.

This module is where callers read the registry: it re-exports the base (rvlab.goals.predicates_base: the class,
`REGISTRY` and the readings of a goal through it), registers the placement predicates
(rvlab.goals.predicates_placement) and parses and evaluates checks. API: `REGISTRY` (name -> predicate
instance), `normalize(check, objects)`, `evaluate(check, pre, post)`, `CheckResult`; `skill_words(kinds)` and
`fitting_examples(checks)`, each class's words for a stored skill and the planner's example that fits it, read
through the registry (agents.naming, agents.planner); `moved_objects`, `rest_places`, `named_point`,
`point_moved`. Inside the core a check is a typed `rvlab.goals.check.Check` (parsed once where a task enters);
its `to_dict()` is the normalised dict of the files', prompts' and recordings' shape.
"""

from __future__ import annotations

from typing import Any, Collection, Mapping

from rvlab.goals import geometry as geo
from rvlab.goals.args import DEFAULT_TOL, MAX_TOL, check_arg
from rvlab.goals.predicates_base import (ALIASES, PLAN_MARGIN, REGISTRY, Args, CheckResult, GoalPredicate, Obs,
                                         RestPlace, SkillWords, fitting_examples, moved_objects, named_point,
                                         point_moved, register, rest_places, skill_words)
from rvlab.goals.predicates_placement import (AlignedRow, At, HeightOf, InBox, Lifted, NearXY, OnTableRest, OnTop,
                                              Order, Spacing, Stack, Unchanged)
from rvlab.textsafe import echo

__all__ = ["ALIASES", "CheckResult", "GoalPredicate", "REGISTRY", "RestPlace", "SkillWords", "evaluate",
           "evaluate_normalised", "fitting_examples", "moved_objects", "named_point", "normalize", "point_moved",
           "register", "rest_places", "skill_words", "DEFAULT_TOL", "MAX_TOL", "PLAN_MARGIN", "Args", "Obs",
           "AlignedRow", "At", "HeightOf", "InBox", "Lifted", "NearXY", "OnTableRest", "OnTop", "Order", "Spacing",
           "Stack", "Unchanged"]


# ------------------------------------------------------------------------------------ parse and evaluate

def normalize(check: Any, objects: Collection[str] | None = None) -> tuple[dict[str, Any], list[str]]:
    """Validate one check against the vocabulary (and the scene's object names when given).

    Returns the check with aliases resolved and defaults filled in, and a list of problems, each naming
    what is allowed. An empty problem list means the check can be evaluated.
    """
    if not isinstance(check, Mapping):
        return {}, [f"a check must be a JSON object like {{\"check\": \"near_xy\", ...}}, got {echo(check)}"]
    data = {ALIASES.get(k, k): v for k, v in check.items()}
    name = data.get("check")
    if name not in REGISTRY:
        return dict(data), [f"unknown check {echo(name)}; allowed: {', '.join(REGISTRY)}"]
    pred = REGISTRY[name]
    out: dict[str, Any] = {"check": name}
    problems: list[str] = []
    arg_names = [a.name for a in pred.args]
    for key in data:
        if key != "check" and key not in arg_names:
            problems.append(f"check {name}: unknown argument {echo(key)}; arguments are {', '.join(arg_names)}")
    movable = [o for o in objects if o != "box"] if objects is not None else None
    for arg in pred.args:
        if arg.name not in data or data[arg.name] is None:
            if arg.required:
                problems.append(f"check {name}: missing argument {arg.name!r} ({pred.signature()})")
            elif arg.default is not None:
                out[arg.name] = arg.default
            continue
        value, arg_problems = check_arg(name, arg, data[arg.name], objects if arg.box else movable)
        problems += arg_problems
        out[arg.name] = value
    if pred.always_extra_problems or not problems:
        problems += pred.extra_problems(out)
    return out, problems


def evaluate(check: Mapping[str, Any], pre: Obs, post: Obs) -> CheckResult:
    """Evaluate one check on the pre/post observations; never raises (a bad check is a failed result)."""
    normalised, problems = normalize(check)
    name = str(normalised.get("check", "invalid"))
    if problems:
        return CheckResult(name, False, "invalid check: " + "; ".join(problems), {}, dict(check))
    return evaluate_normalised(REGISTRY[name], normalised, pre, post)


def evaluate_normalised(pred: GoalPredicate, normalised: Mapping[str, Any], pre: Obs, post: Obs) -> CheckResult:
    """`evaluate` for a check already normalised (a typed `rvlab.goals.check.Check`): no second parse."""
    name = pred.name
    try:
        return pred.evaluate(normalised, pre, post)
    except geo.CheckError as exc:
        return CheckResult(name, False, str(exc), {}, dict(normalised))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        return CheckResult(name, False, f"could not evaluate on this observation: {exc!r}", {}, dict(normalised))

