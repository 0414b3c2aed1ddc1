"""Resolve a proposal's `required_skills` against the library that is really there.

Why: a curriculum (an LLM, or the built-in ladder) names the skills it expects by the names it imagines
(`stack_cubes`), while the library holds what was learned under other names (`stack_two_cubes`). Dropping an
unknown name without a word meant the planner was never shown the one skill the task needed. So each name is
looked up exactly, else by meaning (the name's words as a search query: the library's own retrieval), and
whatever stays unresolved is reported, never dropped.

API: `resolve_required(library, names) -> RequiredSkills` (`library` needs `names()` and `search(query, k)`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable

MIN_SCORE = 0.5
"""Cosine similarity a retrieved skill needs to stand in for a missing name. Measured against the scripted
stand-in's ladder library: "stack two cubes" finds stack_cubes (0.68), "sort by colour" sort_cubes_by_colour
(0.61), an unrelated "fly to moon" scores 0.16; but "stack cubes" finds build_pyramid (0.58). A name is a short
query, so a stand-in is a lead, not a fact: it is shown to the planner and reported as found by meaning."""


@dataclass
class RequiredSkills:
    """Each required name mapped to the library skill that stands for it, and how it was found."""

    resolved: dict[str, str] = field(default_factory=dict)  # required name -> library skill name
    by_retrieval: list[str] = field(default_factory=list)  # the required names found by meaning, not by name
    unresolved: list[str] = field(default_factory=list)

    def skills(self) -> list[str]:
        """The library skills to show, in the order they were required, without repeats."""
        return list(dict.fromkeys(self.resolved.values()))

    def describe(self) -> str:
        """One line for a notice: what was substituted and what is missing ("" when every name was found)."""
        parts = [f"{name} -> {self.resolved[name]} (found by meaning)" for name in self.by_retrieval]
        if self.unresolved:
            parts.append("not in the library: " + ", ".join(self.unresolved))
        return "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        return {"resolved": dict(self.resolved), "by_retrieval": list(self.by_retrieval),
                "unresolved": list(self.unresolved)}


def resolve_required(library: Any, names: Iterable[str], min_score: float = MIN_SCORE) -> RequiredSkills:
    out = RequiredSkills()
    try:
        known = set(library.names())
    except Exception:  # a library that cannot list cannot resolve: everything is reported unresolved
        known = set()
    for name in dict.fromkeys(str(n) for n in names if str(n).strip()):
        if name in known:
            out.resolved[name] = name
            continue
        try:
            hits = library.search(name.replace("_", " "), k=1)
        except Exception:
            hits = []
        hit = hits[0] if hits else None
        if hit is not None and float(getattr(hit, "score", 0.0)) >= min_score:
            out.resolved[name] = str(hit.name)
            out.by_retrieval.append(name)
        else:
            out.unresolved.append(name)
    return out
