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
    goals, guards, tabled = [], [], set()
    for c in normal:
        pred = REGISTRY[c["check"]]
        if c["check"] == "on_table" and c["obj"] in moved:
            tabled.add(c["obj"])
        elif pred.goal:
            goals.append(c)
        else:
            guards.append(c)
    parts = []
    for c in goals:
        text = REGISTRY[c["check"]].words(c)
        own = [o for o in REGISTRY[c["check"]].moved(c) if o in tabled]
        if own:
            text += " on the table"
            tabled -= set(own)
        parts.append(text)
    parts += [REGISTRY["on_table"].words({"obj": o}) for o in moved if o in tabled]
    for c in guards:
        if c["check"] == "unchanged" and not c.get("objs") and set(c.get("except") or []) == set(moved) and moved:
            parts.append("everything else stays")
        else:
            parts.append(REGISTRY[c["check"]].words(c))
    return ", ".join(parts)
