"""A skill's call tree: which stored skills it reaches through `skills.call`, resolved as the sandbox would.

Built from the `calls` recorded in sidecars (read from the code with `ast`), so nothing runs. Missing
callees and cycles are marked rather than raised: the point of `rvlab skills deps` is to show them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from rvlab.library.errors import LibraryError

if TYPE_CHECKING:
    from rvlab.library.store import SkillLibrary


@dataclass
class DepNode:
    name: str
    version: int | None
    status: str = "ok"  # ok | missing | cycle
    children: list["DepNode"] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "version": self.version, "status": self.status,
                "calls": [c.to_dict() for c in self.children]}

    def problems(self) -> list[str]:
        out = [] if self.status == "ok" else [f"{self.name}: {self.status}"]
        for child in self.children:
            out.extend(child.problems())
        return out


def call_tree(library: "SkillLibrary", ref: str, max_depth: int = 32) -> DepNode:
    """The tree under `ref` (NAME or NAME@V); raises SkillNotFound only for the root itself."""
    root = library.get(ref)

    def build(name: str, version: int | None, path: tuple[str, ...]) -> DepNode:
        if name in path:
            return DepNode(name, version, "cycle")
        try:
            record = library.get(name, version)
        except LibraryError:
            return DepNode(name, None, "missing")
        node = DepNode(record.name, record.version)
        if len(path) < max_depth:
            node.children = [build(callee, None, path + (name,)) for callee in record.calls]
        return node

    return build(root.name, root.version, ())


def render_tree(node: DepNode) -> list[str]:
    """Text lines like `tree` prints, with markers for missing skills and cycles."""

    def label(n: DepNode) -> str:
        if n.status == "missing":
            return f"{n.name}  (missing: not in the library)"
        if n.status == "cycle":
            return f"{n.name}  (cycle: already on this path)"
        return f"{n.name}@{n.version}"

    lines = [label(node)]

    def walk(n: DepNode, prefix: str) -> None:
        for i, child in enumerate(n.children):
            last = i == len(n.children) - 1
            lines.append(prefix + ("└── " if last else "├── ") + label(child))
            walk(child, prefix + ("    " if last else "│   "))

    walk(node, "")
    return lines


def callers(library: "SkillLibrary", name: str) -> list[str]:
    """The stored skills (NAME@V, any version) whose code calls `name`: what breaks when `name` is removed."""
    found = []
    for record in library.list():
        if record.name == name:
            continue
        for version in library.records(record.name):
            if name in version.calls:
                found.append(version.ref)
    return found
