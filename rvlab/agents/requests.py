"""Typed requests: the phrasings a person most often types, turned into checks without an LLM.

"stack the red cube on the green one", "put cube_blue in the box", "move cube_red to 0.5, 0.1", "lift the red
cube by 10 cm": each becomes the checks a verifier can evaluate, with the objects resolved by name or by
colour and shape (only when exactly one object matches). A request that names several objects, or any other
phrasing, is left to the LLM (`rvlab.agents.curriculum.proposal_from_user_text`, `rvlab.tasks.given`).

API: `resolve_object(phrase, obs)`, `checks_from_request(text, obs)`, `user_task_name(text, completed)`.
"""

from __future__ import annotations

import re
from typing import Any, Iterable, Mapping

from rvlab.agents import checks as ck
from rvlab.agents.proposal import slug

Obs = Mapping[str, Any]


def resolve_object(phrase: str, obs: Obs) -> str | None:
    """'cube_red', 'the red cube', 'red' -> an object name, when exactly one object matches."""
    objects = obs.get("objects") or {}
    text = phrase.strip().lower()
    for name in objects:
        if re.search(rf"\b{re.escape(name.lower())}\b", text):
            return name
    words = set(re.findall(r"[a-z]+", text))
    matches = [n for n, o in objects.items() if str(o.get("color", "")).lower() in words]
    if any(w in words for w in ("cube", "block")):
        matches = [n for n in matches if objects[n].get("shape", "box") == "box"] or matches
    if "cylinder" in words:
        matches = [n for n in matches if objects[n].get("shape") == "cylinder"] or matches
    return matches[0] if len(matches) == 1 else None


_REQUEST_RULES = (
    ("on_top", re.compile(r"\b(?:stack|put|place|set)\s+(?P<a>.+?)\s+(?:on top of|onto|on)\s+(?P<b>.+)$")),
    ("in_box", re.compile(r"\b(?:put|place|drop|move|set)\s+(?P<a>.+?)\s+(?:into|inside|in)\s+(?:the\s+)?box\b")),
    ("near_xy", re.compile(rf"\b(?:move|put|place|set)\s+(?P<a>.+?)\s+(?:to|at)\s+\(?\s*(?P<x>-?\d+(?:\.\d+)?)\s*,\s*"
                           rf"(?P<y>-?\d+(?:\.\d+)?)")),
    ("lifted", re.compile(r"\b(?:lift|raise|pick up)\s+(?P<a>.+?)(?:\s+(?:by\s+)?(?P<dz>\d+(?:\.\d+)?)\s*"
                          r"(?P<unit>cm|mm|m|metres?|meters?|centimetres?|centimeters?)?\b.*)?\s*$")),
)


def _length(number: str, unit: str | None) -> float:
    """A length a person typed, in metres: '10' 'cm' -> 0.1; a bare number is metres."""
    unit = (unit or "m").lower()
    scale = 0.001 if unit == "mm" else 0.01 if unit.startswith("c") else 1.0
    return round(float(number) * scale, 4)


def checks_from_request(text: str, obs: Obs) -> list[dict[str, Any]] | None:
    """Checks for the phrasings a person most often types; None when the request is not one of them."""
    lowered = " ".join(text.lower().split()).rstrip(".!")
    for kind, pattern in _REQUEST_RULES:
        m = pattern.search(lowered)
        if not m:
            continue
        if re.search(r"\b(?:and|both|all)\b|,", m["a"]):
            continue  # several objects: one rule would narrow the task to the first (the LLM reads lists)
        a = resolve_object(m["a"], obs)
        if a is None:
            continue
        if kind == "on_top":
            b = resolve_object(m["b"], obs)
            if b is None or b == a:
                continue
            checks: list[dict[str, Any]] = [{"check": "on_top", "a": a, "b": b, "tol": ck.DEFAULT_TOL}]
        elif kind == "in_box":
            checks = [{"check": "in_box", "obj": a, "tol": ck.DEFAULT_TOL}]
        elif kind == "near_xy":
            checks = [{"check": "near_xy", "obj": a, "xy": [float(m["x"]), float(m["y"])], "tol": ck.DEFAULT_TOL},
                      {"check": "on_table", "obj": a, "tol": ck.DEFAULT_TOL}]
        else:
            checks = [{"check": "lifted", "obj": a, "dz": _length(m["dz"], m["unit"]) if m["dz"] else 0.05}]
        if len(obs.get("objects") or {}) > 1 and kind != "lifted":
            checks.append({"check": "unchanged", "except": [a], "tol": ck.DEFAULT_TOL})
        return checks
    return None


def user_task_name(text: str, completed: Iterable[str]) -> str:
    """`user_<first words>` for a typed task, numbered when that name was already completed."""
    words = [w for w in slug(text).split("_") if w and w not in ("the", "a", "an", "please")][:5]
    base = ("user_" + "_".join(words))[:50].rstrip("_") if words else "user_task"
    done = {c.lower() for c in completed}
    name, n = base, 2
    while name in done:
        name, n = f"{base}_{n}", n + 1
    return name
