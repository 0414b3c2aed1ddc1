"""The loop's decomposition of a task (`DecompositionReady`) as the lab's compact list of sub-goals:
`1. cube_blue -> box spot [0.47, 0.24, 0.031] (covered by put_cube_in_box)`.

Kept apart from the task card so the format has one home; it reads the event's plain dict defensively
(a sub-goal without `text` is described from its fields), since a person reads it, nothing parses it.
"""

from __future__ import annotations

from typing import Any, Mapping

from rich.text import Text


def _vec(v: Any) -> str:
    if isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v):
        return "[" + ", ".join(format(round(float(x), 3), "g") for x in v) + "]"
    return str(v)


def _goals(decomposition: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    return [g for g in decomposition.get("subgoals") or [] if isinstance(g, Mapping)]


def subgoal_text(goal: Mapping[str, Any]) -> str:
    """`obj -> where` from the sub-goal's action, target and support (the loop's own `text` is written for the
    planner's prompt and is longer); the `text` only for an action this list does not know."""
    obj, action, target = goal.get("obj", "?"), goal.get("action", ""), goal.get("target")
    at = f" {_vec(target)}" if target is not None else ""
    if action == "stack_on":
        where = f"on {goal['support']}" if goal.get("support") else f"stacked at{at}"
    elif action == "in_box":
        where = f"box spot{at}"
    elif action == "out_of_the_way":
        where = f"out of the way{at}"
    elif action == "place" or not goal.get("text"):
        where = at.strip() or "?"
    else:
        return " ".join(str(goal["text"]).split())
    return f"{obj} -> {where}"


def subgoal_lines(decomposition: Mapping[str, Any]) -> list[str]:
    """`n. <sub-goal> (covered by <skill>)`, numbered from 1 in the loop's order."""
    lines = []
    for n, goal in enumerate(_goals(decomposition), 1):
        covered = goal.get("covered_by")
        lines.append(f"{n}. {subgoal_text(goal)}" + (f" (covered by {covered})" if covered else ""))
    return lines


def render_decomposition(decomposition: Mapping[str, Any]) -> Text:
    """The task card's sub-goals section; sub-goals a skill covers green, the rest plain; then the notes."""
    goals = _goals(decomposition)
    text = Text()
    text.append("sub-goals:", style="bold dim")
    text.append("\n" if goals else " none\n", style="dim")
    for line, goal in zip(subgoal_lines(decomposition), goals):
        text.append("  " + line + "\n", style="green" if goal.get("covered_by") else "")
    if decomposition.get("whole_by"):
        text.append(f"  all in one call of the learned skill {decomposition['whole_by']}\n", style="green")
    for note in [*(decomposition.get("notes") or []), *(decomposition.get("pushes") or [])]:
        text.append(f"  note: {note}\n", style="italic dim")
    text.rstrip()
    return text


__all__ = ["render_decomposition", "subgoal_lines", "subgoal_text"]
