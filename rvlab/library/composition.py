"""How much a library compounds: which learned skills call other learned skills, how deep, and what that saves.

The reference system's finding is that composition makes learning scale (a line arrangement shrinks from about
200 lines to about 20 once it calls verified primitives). These figures make that visible for a library:
- composition rate: learned skills that call at least one learned skill, over all learned skills;
- depth: the levels of its call tree as `rvlab skills deps` draws it, counting itself (a learned skill that
  calls only the seed pick-and-place has depth 2; one that calls such a skill, 3);
- for each composed skill, its own code lines against the lines it would take with every skill it reaches
  inlined once (each callee counted once, as a helper function would be).
Built from the calls recorded in the sidecars, the ones `rvlab skills deps` follows, so the two agree; the same
figures are computed for a run's stored skills in `rvlab report` (`rvlab.runs.reuse`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Mapping

if TYPE_CHECKING:
    from rvlab.library.store import SkillLibrary


@dataclass
class ComposedSkill:
    ref: str
    calls_learned: list[str]  # learned skills it calls directly
    depth: int
    own_lines: int
    inlined_lines: int


@dataclass
class Composition:
    learned: int = 0
    composed: int = 0
    max_depth: int = 0
    skills: list[ComposedSkill] = field(default_factory=list)  # the composed ones, deepest first

    @property
    def rate(self) -> float:
        return self.composed / self.learned if self.learned else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"learned": self.learned, "composed": self.composed, "rate": round(self.rate, 4),
                "max_depth": self.max_depth, "skills": [asdict(s) for s in self.skills]}

    def summary(self) -> str:
        if not self.learned:
            return "composition: no learned skills"
        text = (f"composition: {self.composed} of {self.learned} learned skills call a learned skill "
                f"({self.rate:.0%}), up to {self.max_depth} levels deep")
        if self.skills:
            own = sum(s.own_lines for s in self.skills)
            inlined = sum(s.inlined_lines for s in self.skills)
            text += f"; composed skills {own} lines, {inlined} inlined"
        return text


def code_lines(source: str) -> int:
    """Lines that hold code: not blank, not only a comment."""
    return sum(1 for line in source.splitlines() if line.strip() and not line.strip().startswith("#"))


@dataclass(frozen=True)
class Node:
    """What the figures need of one skill: whom it calls, its code lines, whether it was learned."""

    ref: str
    calls: tuple[str, ...]
    lines: int
    learned: bool


def figures(nodes: Mapping[str, Node]) -> Composition:
    """The figures over `nodes` (by name); callees that are not among them count as nothing."""

    def depth(name: str, path: tuple[str, ...]) -> int:
        below = [depth(c, path + (name,)) for c in nodes[name].calls if c in nodes and c not in path + (name,)]
        return 1 + max(below, default=0)

    def reached(name: str, seen: set[str]) -> set[str]:
        for callee in nodes[name].calls:
            if callee in nodes and callee not in seen and callee != name:
                seen.add(callee)
                reached(callee, seen)
        return seen

    learned = sorted(n for n, node in nodes.items() if node.learned)
    out = Composition(learned=len(learned))
    for name in learned:
        node = nodes[name]
        direct = sorted({c for c in node.calls if c in nodes and nodes[c].learned and c != name})
        d = depth(name, ())
        out.max_depth = max(out.max_depth, d)
        if direct:
            out.composed += 1
            inlined = node.lines + sum(nodes[n].lines for n in reached(name, set()))
            out.skills.append(ComposedSkill(node.ref, direct, d, node.lines, inlined))
    out.skills.sort(key=lambda s: (-s.depth, s.ref))
    return out


def composition(library: "SkillLibrary") -> Composition:
    """The figures for the current version of every skill in `library` (the calls `skills deps` follows)."""
    nodes = {}
    for r in library.list():
        nodes[r.name] = Node(f"{r.name}@{r.version}", tuple(r.calls),
                             code_lines(library.read_source(r.name, r.version)),
                             getattr(r.provenance, "source", "") == "learned")
    return figures(nodes)
