"""Skill reuse: which of a run's stored skills call other skills, and how long composed and primitive skills are.

The point of a skill library is composition: a learned skill that calls `pick_and_place_cube` is a few
lines, one written against the robot API alone is many. Calls are read from the code with `ast` (the same
`skills.call("name", ...)` rule the library uses), never by running it.

Which skills: those the run stored (its `skill_stored` events), read from the run's library at the exact
version, or, when the library is gone, from the attempt's `code.py`; plus the library's seed skills, so a
run whose learned skills are all composed still has primitives to compare with. A *composed* skill calls
at least one other skill; a *primitive* calls none. Lines of code are non-blank lines that are not only a
comment.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from rvlab.runs.rundir import RunDir


@dataclass(frozen=True)
class SkillInfo:
    name: str
    version: int
    origin: str  # learned | seed
    calls: tuple[str, ...]
    loc: int
    found_in: str  # library | attempt
    task_id: int | None = None

    @property
    def composed(self) -> bool:
        return bool(self.calls)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "version": self.version, "origin": self.origin, "calls": list(self.calls),
                "loc": self.loc, "composed": self.composed, "found_in": self.found_in, "task_id": self.task_id}


def count_loc(source: str) -> int:
    from rvlab.library.composition import code_lines

    return code_lines(source)


def skill_calls(source: str) -> tuple[str, ...]:
    from rvlab.library.errors import InvalidSkill
    from rvlab.library.skillfile import parse_skill

    try:
        return tuple(parse_skill(source).calls)
    except InvalidSkill:
        return ()


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        return None


def _seed_skills(library: Path) -> list[SkillInfo]:
    out = []
    for sidecar in sorted((library / "skills").glob("*/v*.json")):
        try:
            data = json.loads(sidecar.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            continue
        if (data.get("provenance") or {}).get("source") != "seed":
            continue
        source = _read(sidecar.with_suffix(".py"))
        if source is None:
            continue
        out.append(SkillInfo(str(data.get("name") or sidecar.parent.name), int(data.get("version") or 1), "seed",
                             skill_calls(source), count_loc(source), "library"))
    return out


def run_skills(run: RunDir) -> list[SkillInfo]:
    """The run's learned skills (in the order stored) followed by its library's seed skills."""
    library = run.library_dir()
    learned = []
    for event in run.events:
        if event.get("kind") != "skill_stored":
            continue
        name, version = str(event.get("name")), int(event.get("version") or 1)
        source, found_in = None, "library"
        if library is not None:
            source = _read(library / "skills" / name / f"v{version}.py")
        if source is None:
            source, found_in = run.read_attempt(int(event.get("task_id") or 0), int(event.get("attempt") or 0),
                                                "code.py"), "attempt"
        if source is None:
            continue
        learned.append(SkillInfo(name, version, "learned", skill_calls(source), count_loc(source), found_in,
                                 int(event.get("task_id") or 0)))
    return learned + (_seed_skills(library) if library is not None else [])


def _mean(values: list[int]) -> float | None:
    return round(sum(values) / len(values), 2) if values else None


@dataclass
class ReuseMetrics:
    learned: int = 0
    composed: int = 0  # learned skills that call other skills
    composed_loc: list[int] = field(default_factory=list)  # every composed skill (learned and seed)
    primitive_loc: list[int] = field(default_factory=list)  # every primitive skill (learned and seed)
    reused: dict[str, int] = field(default_factory=dict)  # callee -> number of learned skills calling it

    @property
    def share_composed(self) -> float | None:
        return round(self.composed / self.learned, 4) if self.learned else None

    def to_dict(self) -> dict[str, Any]:
        return {"learned": self.learned, "composed": self.composed, "share_composed": self.share_composed,
                "composed_skills": len(self.composed_loc), "composed_loc_mean": _mean(self.composed_loc),
                "primitive_skills": len(self.primitive_loc), "primitive_loc_mean": _mean(self.primitive_loc),
                "reused": dict(self.reused), "distinct_reused": len(self.reused)}


def reuse_metrics(skills: Iterable[SkillInfo]) -> ReuseMetrics:
    """Figures over learned skills (every one, also the same skill learned by two runs) and seed skills
    (each distinct seed once, however many runs' libraries hold it)."""
    learned: list[SkillInfo] = []
    seeds: dict[tuple[str, int, int, tuple[str, ...]], SkillInfo] = {}
    for s in skills:
        if s.origin == "learned":
            learned.append(s)
        else:
            seeds.setdefault((s.name, s.version, s.loc, s.calls), s)
    pool = learned + list(seeds.values())
    reused = Counter(callee for s in learned for callee in s.calls)
    return ReuseMetrics(learned=len(learned), composed=sum(s.composed for s in learned),
                        composed_loc=[s.loc for s in pool if s.composed],
                        primitive_loc=[s.loc for s in pool if not s.composed],
                        reused=dict(sorted(reused.items(), key=lambda kv: (-kv[1], kv[0]))))


def run_composition(skills: Iterable[SkillInfo]) -> dict[str, Any]:
    """One run's composition figures (`rvlab.library.composition`): learned skills calling a learned skill,
    call-tree depth, own vs inlined lines. The latest stored version of each name stands for it, as in the
    run's library, so the figures agree with `rvlab skills deps` on that library."""
    from rvlab.library.composition import Node, figures

    nodes: dict[str, Node] = {}
    for s in skills:
        if s.origin == "seed" and s.name in nodes:
            continue
        nodes[s.name] = Node(f"{s.name}@{s.version}", s.calls, s.loc, s.origin == "learned")
    return figures(nodes).to_dict()


def sum_compositions(runs: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Several runs' figures together: counts added, the deepest tree, every composed skill."""
    runs = list(runs)
    learned = sum(r["learned"] for r in runs)
    composed = sum(r["composed"] for r in runs)
    return {"learned": learned, "composed": composed, "rate": round(composed / learned, 4) if learned else 0.0,
            "max_depth": max((r["max_depth"] for r in runs), default=0),
            "skills": [s for r in runs for s in r["skills"]]}


def solved_by_reuse(tasks: Iterable[Mapping[str, Any]], composition: Mapping[str, Any] | None) -> dict[str, Any]:
    """Verified tasks whose solution is the library at work: its verified code calls a learned skill (the
    task's `calls_learned`, stored or not; for older runs without it, the skill stored for it calls one), or
    its code did what a library skill already does, so nothing new was stored (`same_as`, one skill per
    behaviour). `directly`: how many of them direct reuse verified with no planner call (`reuse_verified`).

    Why beside the composition rate: once a general skill is learned (a row of cubes at given targets), every
    later arrangement is that skill called with other targets. Those tasks add no skill, so the rate over stored
    skills does not see them; this figure does."""
    composed = {str(s.get("ref", "")).split("@")[0] for s in (composition or {}).get("skills") or []}
    verified = [t for t in tasks if t.get("success")]
    by_composed = [str(t.get("name")) for t in verified
                   if not t.get("same_as") and (t.get("calls_learned")
                                                or str(t.get("skill") or "").split("@")[0] in composed)]
    by_existing = [str(t.get("name")) for t in verified if t.get("same_as")]
    directly = [str(t.get("name")) for t in verified if t.get("reuse_verified")]  # no planner call (loop.reuse)
    return {"verified": len(verified), "by_composed_skill": len(by_composed), "by_existing_skill": len(by_existing),
            "tasks": by_composed + by_existing, "directly": len(directly)}


def sum_solved_by_reuse(parts: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    parts = list(parts)
    return {"verified": sum(p["verified"] for p in parts),
            "by_composed_skill": sum(p["by_composed_skill"] for p in parts),
            "by_existing_skill": sum(p["by_existing_skill"] for p in parts),
            "tasks": [t for p in parts for t in p["tasks"]],
            "directly": sum(p.get("directly", 0) for p in parts)}
