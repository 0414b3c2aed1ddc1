"""Read-back: a goal's checks said back as one plain sentence, from each predicate's own words, so a person sees
what rvlab will verify before anything runs ("put cube_blue halfway between cube_red and cube_green on the
table, everything else stays").

Why: a derived goal that is wrong is verified as wrong without a word (issue 29); a sentence a person reads
before the planner runs is where the mistake shows. The words are the predicates' (`GoalPredicate.words`),
so a new predicate brings its own; this module only orders and joins them: goals first, then what rests on
the table (folded into the goal that moves that object), then what stays.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from rvlab.goals.predicates import REGISTRY, moved_objects, normalize

__all__ = ["readback"]


def readback(checks: Sequence[Any]) -> str:
    """One sentence for the checks (normalised here; a check that is not valid is said by its name)."""
    normal = []
    for raw in checks:
        c, problems = normalize(raw.to_dict() if hasattr(raw, "to_dict") else raw)  # a typed Check, or a dict
        if problems:  # validation names the problem; the sentence says only that there is one
            return f"not a goal yet: {problems[0]}"
        normal.append(c)
    if not normal:
        return "no checks: the critic alone judges"
    moved = moved_objects(normal)
    goals, guards, rest = [], [], {}  # rest: a moved object -> (where it rests, the check that says so)
    for c in normal:
        pred = REGISTRY[c["check"]]
        qualified = pred.qualifies(c)
        if qualified is not None and qualified[0] in moved:
            rest[qualified[0]] = (qualified[1], c)
        elif pred.goal:
            goals.append(c)
        else:
            guards.append(c)
    parts = []
    for c in goals:
        text = REGISTRY[c["check"]].words(c)
        own = [o for o in REGISTRY[c["check"]].moved(c) if o in rest]
        if own:  # said once for the goal, for every object of it that rests there
            text += f" {rest[own[0]][0]}"
            for o in own:
                rest.pop(o)
        parts.append(text)
    parts += [REGISTRY[rest[o][1]["check"]].words(rest[o][1]) for o in moved if o in rest]  # no goal said them
    parts += [REGISTRY[c["check"]].words_beside(c, moved) for c in guards]
    return ", ".join(parts)
