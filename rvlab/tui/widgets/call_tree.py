"""A skill's call tree (which skills it calls through `skills.call`), from rvlab.library.deps."""

from __future__ import annotations

from typing import Any

from textual.widgets import Tree


class CallTree(Tree):
    def __init__(self, **kw: Any) -> None:
        super().__init__("calls", **kw)
        self.show_root = True
        self.border_title = "call tree"

    def show_node(self, node: Any) -> None:
        """`node` is a `rvlab.library.deps.DepNode` (or None to clear)."""
        self.clear()
        if node is None:
            self.root.set_label("calls")
            return
        self.root.set_label(self._label(node))

        def add(parent: Any, n: Any) -> None:
            for child in n.children:
                branch = parent.add(self._label(child), expand=True) if child.children else parent.add_leaf(
                    self._label(child))
                add(branch, child)

        add(self.root, node)
        self.root.expand_all()

    @staticmethod
    def _label(n: Any) -> str:
        if n.status == "missing":
            return f"{n.name} (missing)"
        if n.status == "cycle":
            return f"{n.name} (cycle)"
        return f"{n.name}@{n.version}"
