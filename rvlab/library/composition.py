"""How much a library compounds: which learned skills call other learned skills, how deep, and what that saves.

The reference system's finding is that composition makes learning scale (a line arrangement shrinks from about
200 lines to about 20 once it calls verified primitives). These figures make that visible for a library:
- composition rate: learned skills that call at least one learned skill, over all learned skills;
- depth: the levels of its call tree as `rvlab skills deps` draws it, counting itself (a learned skill that
  calls only the seed pick-and-place has depth 2; one that calls such a skill, 3);
- for each composed skill, its own code lines against the lines it would take with every skill it reaches
  inlined once (each callee counted once, as a helper function would be).
Built from the same call tree as `rvlab skills deps` (`rvlab.library.deps.call_tree`), so the two agree.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

from rvlab.library.deps import DepNode, call_tree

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


def composition(library: "SkillLibrary") -> Composition:
    """The figures for the current version of every learned skill in `library`."""
    records = {r.name: r for r in library.list()}
    learned = {n for n, r in records.items() if getattr(r.provenance, "source", "") == "learned"}
    lines: dict[str, int] = {}

    def own(name: str) -> int:
        if name not in lines:
            record = records[name]
            lines[name] = code_lines(library.read_source(record.name, record.version))
        return lines[name]

    def reached(node: DepNode, seen: set[str]) -> set[str]:
        for child in node.children:
            if child.status == "ok" and child.name in records and child.name not in seen:
                seen.add(child.name)
                reached(child, seen)
        return seen

    def depth(node: DepNode) -> int:
        below = [depth(c) for c in node.children if c.status == "ok"]
        return 1 + max(below, default=0)

    out = Composition(learned=len(learned))
    for name in sorted(learned):
        tree = call_tree(library, name)
        direct = sorted({c.name for c in tree.children if c.status == "ok" and c.name in learned})
        d = depth(tree)
        out.max_depth = max(out.max_depth, d)
        if direct:
            out.composed += 1
            inlined = own(name) + sum(own(n) for n in reached(tree, set()))
            out.skills.append(ComposedSkill(f"{tree.name}@{tree.version}", direct, d, own(name), inlined))
    out.skills.sort(key=lambda s: (-s.depth, s.ref))
    return out
