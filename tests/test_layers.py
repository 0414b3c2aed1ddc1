"""Layer contracts between rvlab's packages, checked on the source with `ast` (no import, no new dependency).

The intended arrows (docs/ARCHITECTURE.md, "Layer contracts"): sim <- sandbox <- library, goals, agents <- tasks
<- loop <- runs, headless, tui, bench and the command modules at the top; only rvlab.tui imports textual or rich;
nothing imports cli.py (but `python -m rvlab`), whose handlers share `rvlab.usage`, a leaf. Every `import` /
`from ... import` counts, wherever it is: at module level, inside a function (a lazy import is still a
dependency), under `if TYPE_CHECKING:`, `importlib.import_module("literal")`, and a handler named by a string
literal `"rvlab.module:function"` (how cli.py dispatches). No import circle is allowed, in any of those scopes:
neither between two rvlab modules (a circle through a function-level import is a circle still: the two modules
cannot be read, tested or moved apart) nor between the top-level packages.

A contract the current code breaks is not silenced: it is a named entry in KNOWN with the reason, and an
entry that no longer matches an import fails too, so the list only shrinks.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "rvlab"

# the top of the arrows: what runs a session or a command (and cli.py, which nothing imports)
TOP = ("rvlab.runs", "rvlab.headless", "rvlab.tui", "rvlab.bench", "rvlab.cli")

# importer (a package prefix) -> packages it must not import from
FORBIDDEN: dict[str, tuple[str, ...]] = {
    "rvlab.sim": ("rvlab.sandbox", "rvlab.library", "rvlab.goals", "rvlab.agents", "rvlab.tasks", "rvlab.loop",
                  *TOP),
    "rvlab.sandbox": ("rvlab.library", "rvlab.goals", "rvlab.agents", "rvlab.tasks", "rvlab.loop", *TOP),
    "rvlab.library": ("rvlab.agents", "rvlab.tasks", "rvlab.loop", *TOP),
    # the goal model (predicates, geometry, table layout, solver): below the agents, beside the sim
    "rvlab.goals": ("rvlab.agents", "rvlab.library", "rvlab.sandbox", "rvlab.tasks", "rvlab.loop", *TOP),
    # the LLM roles and their backends: below the tasks from people and the loop
    "rvlab.agents": ("rvlab.tasks", "rvlab.loop", *TOP),
    "rvlab.tasks": ("rvlab.loop", *TOP),
    # the loop writes its run record itself (rvlab.loop.recorder); rvlab.runs reads it back
    "rvlab.loop": TOP,
    # the top: each of these may use the loop and what is below it, never one another's UI
    "rvlab.runs": ("rvlab.tui", "rvlab.headless", "rvlab.bench"),
    "rvlab.headless": ("rvlab.tui", "rvlab.bench"),
    "rvlab.bench": ("rvlab.tui", "rvlab.headless", "rvlab.runs"),
    "rvlab.tui": ("rvlab.headless", "rvlab.bench"),
    # what every command handler shares with cli.py: a leaf
    "rvlab.usage": ("rvlab",),
}

# Known violations, (importing module, imported module) -> why it is still there. Fix the import, then remove
# the entry (test_known_violations_are_still_real fails until you do).
KNOWN: dict[tuple[str, str], str] = {}

# Only these may import textual or rich. rvlab/cli.py is not among them: it launches the lab by name
# ("rvlab.tui.launch:cmd_lab", "rvlab.tui.serve:cmd_serve" through importlib), never importing textual itself.
UI_PACKAGES = ("rvlab.tui",)
UI_LIBRARIES = ("textual", "rich")


@dataclass(frozen=True)
class Import:
    importer: str  # module doing the import, e.g. rvlab.sandbox.sources
    imported: str  # module imported, e.g. rvlab.library.store (a name from a module counts as the module)
    path: str  # file, relative to the repository
    line: int
    scope: str  # "module" (runs at import time), "function" (lazy), "type_checking" or "by_name" ("mod:func")

    def where(self) -> str:
        return f"{self.path}:{self.line} ({self.scope})"


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports_of(source: str, module: str, *, is_package: bool, path: str = "<string>",
               is_module=lambda name: False) -> list[Import]:
    """Every import in `source` (module `module`), with its scope; `from M import n` is M.n when that is a
    module (`is_module`), else M."""
    tree = ast.parse(source, path)
    package = module if is_package else module.rpartition(".")[0]
    found: list[Import] = []

    def add(target: str, node: ast.AST, scope: str) -> None:
        found.append(Import(module, target, path, node.lineno, scope))  # type: ignore[attr-defined]

    def visit(node: ast.AST, scope: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, "function" if scope == "module" else scope)
            elif isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.body:
                    visit(ast.Module(body=[stmt], type_ignores=[]), "type_checking")
                for stmt in child.orelse:
                    visit(ast.Module(body=[stmt], type_ignores=[]), scope)
            elif isinstance(child, ast.Import):
                for alias in child.names:
                    add(alias.name, child, scope)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[:len(base) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                for alias in child.names:
                    add(f"{target}.{alias.name}" if is_module(f"{target}.{alias.name}") else target, child, scope)
            elif isinstance(child, (ast.Constant, ast.JoinedStr)) and (target := _handler_module(child)):
                add(target, child, "by_name")
            elif (isinstance(child, ast.Call) and child.args and isinstance(child.args[0], ast.Constant)
                  and isinstance(child.args[0].value, str)
                  and ((isinstance(child.func, ast.Attribute) and child.func.attr == "import_module")
                       or (isinstance(child.func, ast.Name) and child.func.id == "import_module"))):
                add(child.args[0].value, child, scope)
                visit(child, scope)
            else:
                visit(child, scope)

    visit(tree, "module")
    return found


HANDLER = re.compile(r"(rvlab(?:\.[A-Za-z_]\w*)+):([A-Za-z_]\w*)?")


def _handler_module(node: ast.Constant | ast.JoinedStr) -> str | None:
    """`"rvlab.sim.commands:cmd_scene_list"`, or an f-string that starts `"rvlab.library.commands:cmd_skills_"`
    -> the module it names (cli.py's handlers, resolved through importlib)."""
    if isinstance(node, ast.JoinedStr):
        first = node.values[0] if node.values else None
        text = first.value if isinstance(first, ast.Constant) else None
    else:
        text = node.value
    match = HANDLER.fullmatch(text) if isinstance(text, str) else None
    return match.group(1) if match and (match.group(2) or isinstance(node, ast.JoinedStr)) else None


def _is_rvlab_module(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def collect(package: Path = PACKAGE) -> list[Import]:
    out: list[Import] = []
    for path in sorted(package.rglob("*.py")):
        if "_data" in path.relative_to(package).parts or "__pycache__" in path.parts:
            continue  # the wheel's data packages (scenes, prompts, seed skills) are not rvlab's code
        out += imports_of(path.read_text(encoding="utf-8"), module_name(path, package.parent),
                          is_package=path.name == "__init__.py", path=str(path.relative_to(package.parent)),
                          is_module=_is_rvlab_module)
    return out


@pytest.fixture(scope="module")
def imports() -> list[Import]:
    found = collect()
    assert len({i.importer for i in found}) > 50, "the walk found too few modules: is PACKAGE right?"
    return found


def within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def contract_violations(imports: list[Import]) -> list[tuple[Import, str, str]]:
    """(import, layer of the importer, package it must not import) for every broken contract."""
    out = []
    for imp in imports:
        for layer, banned in FORBIDDEN.items():
            if within(imp.importer, layer):
                out += [(imp, layer, b) for b in banned if within(imp.imported, b)]
    return out


def test_layer_contracts(imports: list[Import]) -> None:
    bad = [f"{imp.importer} imports {imp.imported} at {imp.where()}: {layer} must not import {banned}"
           for imp, layer, banned in contract_violations(imports) if (imp.importer, imp.imported) not in KNOWN]
    assert not bad, "layer contracts broken (docs/ARCHITECTURE.md, Layer contracts):\n" + "\n".join(bad)


def test_known_violations_are_still_real(imports: list[Import]) -> None:
    seen = {(imp.importer, imp.imported) for imp, _, _ in contract_violations(imports)}
    stale = [f"{a} -> {b}" for a, b in KNOWN if (a, b) not in seen]
    assert not stale, "fixed (or moved): remove from KNOWN in tests/test_layers.py: " + ", ".join(stale)


def test_only_the_tui_imports_textual_or_rich(imports: list[Import]) -> None:
    ui = [imp for imp in imports if imp.imported.split(".")[0] in UI_LIBRARIES]
    assert any(within(imp.importer, "rvlab.tui") for imp in ui), "the walk missed the TUI's textual imports"
    bad = [f"{imp.importer} imports {imp.imported} at {imp.where()}" for imp in ui
           if not any(within(imp.importer, p) for p in UI_PACKAGES)]
    assert not bad, "only rvlab.tui may import textual or rich:\n" + "\n".join(bad)


def top_level(module: str) -> str:
    """rvlab.sim.world -> rvlab.sim; rvlab.loop -> rvlab.loop; rvlab -> rvlab."""
    return ".".join(module.split(".")[:2])


SCOPES = ("module", "function", "type_checking", "by_name")


def package_graph(imports: list[Import], scopes: tuple[str, ...] = ("module",)) -> dict[str, dict[str, Import]]:
    """Top-level package -> package it imports (in `scopes`; by default at import time) -> one import that
    makes the edge."""
    graph: dict[str, dict[str, Import]] = {}
    for imp in imports:
        if imp.scope not in scopes or not within(imp.imported, "rvlab"):
            continue
        a, b = top_level(imp.importer), top_level(imp.imported)
        if a != b and b != "rvlab":  # every module imports the root package; that is no arrow
            graph.setdefault(a, {}).setdefault(b, imp)
    return graph


def find_cycle(graph: dict[str, dict[str, object]]) -> list[str] | None:
    """One cycle as a path [a, b, ..., a], or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def dfs(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, {})):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := dfs(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := dfs(start)):
            return cycle
    return None


def module_graph(imports: list[Import], scopes: tuple[str, ...] = SCOPES) -> dict[str, dict[str, Import]]:
    """rvlab module -> rvlab module it imports (in `scopes`; by default every one) -> one import that makes the
    edge. `from rvlab.loop import build_session` is an edge to rvlab.loop (its __init__), and a name that is no
    module of the walk counts as the nearest module above it."""
    modules = {imp.importer for imp in imports}

    def nearest(name: str) -> str:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name

    graph: dict[str, dict[str, Import]] = {}
    for imp in imports:
        if imp.scope not in scopes or not within(imp.imported, "rvlab"):
            continue
        target = nearest(imp.imported)
        if target and target != imp.importer and target != "rvlab":
            graph.setdefault(imp.importer, {}).setdefault(target, imp)
    return graph


def all_cycles(graph: dict[str, dict[str, object]]) -> list[list[str]]:
    """One cycle [a, b, ..., a] in each strongly connected part of the graph that has more than one node."""
    out = []
    left = {a: dict(b) for a, b in graph.items()}
    while cycle := find_cycle(left):
        out.append(cycle)
        for node in cycle:  # report each circle's part once: drop the nodes of the found cycle and go on
            left.pop(node, None)
        left = {a: {b: e for b, e in d.items() if b not in cycle} for a, d in left.items()}
    return out


def _describe(graph: dict[str, dict[str, Import]], cycle: list[str]) -> str:
    return " -> ".join(cycle) + "".join(
        f"\n    {graph[a][b].importer} imports {graph[a][b].imported} at {graph[a][b].where()}"
        for a, b in zip(cycle, cycle[1:]))


def test_no_import_cycle_between_top_level_packages(imports: list[Import]) -> None:
    """Counted in every scope: a lazy import back is still a circle between the two packages' layers."""
    graph = package_graph(imports, SCOPES)
    cycles = all_cycles(graph)
    assert not cycles, "import cycle between top-level packages:\n" + "\n".join(_describe(graph, c) for c in cycles)


def test_no_import_cycle_between_modules(imports: list[Import]) -> None:
    """No two rvlab modules import each other, directly or round a circle, in any scope (a function-level or
    TYPE_CHECKING import, a handler named by a string)."""
    graph = module_graph(imports)
    assert len(graph) > 50, "the module graph is too small: is the walk right?"
    cycles = all_cycles(graph)
    assert not cycles, "import cycle between rvlab modules:\n" + "\n".join(_describe(graph, c) for c in cycles)


def test_nothing_imports_the_cli(imports: list[Import]) -> None:
    """cli.py dispatches to the handlers; they take UsageError and settings_overrides from rvlab.usage."""
    bad = [f"{imp.importer} imports {imp.imported} at {imp.where()}" for imp in imports
           if within(imp.imported, "rvlab.cli") and imp.importer != "rvlab.__main__"]
    assert not bad, "only rvlab.__main__ imports rvlab.cli (a handler takes its errors from rvlab.usage):\n" \
        + "\n".join(bad)


def test_cli_handlers_are_seen(imports: list[Import]) -> None:
    handlers = {imp.imported for imp in imports if imp.importer == "rvlab.cli" and imp.scope == "by_name"}
    assert {"rvlab.tui.launch", "rvlab.headless", "rvlab.completion", "rvlab.library.commands"} <= handlers, handlers


MAX_MODULE_LINES = 500


def test_no_module_over_500_lines() -> None:
    """A module that outgrows 500 lines is cut by job (docs/ARCHITECTURE.md), as agents/decompose.py was."""
    long = sorted(f"{path.relative_to(ROOT)}: {n} lines" for path in PACKAGE.rglob("*.py")
                  if "_data" not in path.relative_to(PACKAGE).parts and "__pycache__" not in path.parts
                  and (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES)
    assert not long, f"modules over {MAX_MODULE_LINES} lines (cut them by job):\n" + "\n".join(long)


def test_every_contract_names_real_packages() -> None:
    names = [*FORBIDDEN, *(b for banned in FORBIDDEN.values() for b in banned)]
    missing = sorted({n for n in names if n != "rvlab" and not _is_rvlab_module(n)})
    assert not missing, f"contracts name packages that do not exist: {missing}"


# -- the checker itself ------------------------------------------------------------------------------------


def test_imports_are_found_in_every_scope() -> None:
    source = (
        "from __future__ import annotations\n"
        "import os\n"
        "from typing import TYPE_CHECKING\n"
        "from . import sibling\n"
        "from ..other import thing\n"
        "if TYPE_CHECKING:\n"
        "    from rvlab.library.store import SkillLibrary\n"
        "else:\n"
        "    import json\n"
        "try:\n"
        "    import textual\n"
        "except ImportError:\n"
        "    pass\n"
        "class A:\n"
        "    import rich\n"
        "    def m(self):\n"
        "        from rvlab.agents import naming\n"
        "def f():\n"
        "    import importlib\n"
        "    return importlib.import_module('rvlab.tui.app')\n"
    )
    found = imports_of(source, "rvlab.pkg.mod", is_package=False,
                       is_module=lambda n: n in ("rvlab.pkg.sibling", "rvlab.agents.naming"))
    got = {(i.imported, i.scope) for i in found}
    assert got >= {("os", "module"), ("rvlab.pkg.sibling", "module"), ("rvlab.other", "module"),
                   ("rvlab.library.store", "type_checking"), ("json", "module"), ("textual", "module"),
                   ("rich", "module"), ("rvlab.agents.naming", "function"), ("importlib", "function"),
                   ("rvlab.tui.app", "function")}, got


def test_cycle_finder_reports_the_path() -> None:
    assert find_cycle({"a": {"b": 1}, "b": {"c": 1}, "c": {}}) is None
    assert find_cycle({"a": {"b": 1}, "b": {"c": 1}, "c": {"b": 1}}) == ["b", "c", "b"]
    graph = package_graph([Import("rvlab.x.m", "rvlab.y", "x.py", 1, "module"),
                           Import("rvlab.y", "rvlab.x.n", "y.py", 2, "module"),
                           Import("rvlab.z", "rvlab.x", "z.py", 3, "function")])
    assert find_cycle(graph) == ["rvlab.x", "rvlab.y", "rvlab.x"]
    assert "rvlab.z" not in graph  # a function-local import cannot make an import-time cycle
    assert "rvlab.z" in package_graph([Import("rvlab.z", "rvlab.x", "z.py", 3, "function")], SCOPES)


def test_every_cycle_is_reported() -> None:
    graph = {"a": {"b": 1}, "b": {"a": 1}, "c": {"d": 1}, "d": {"e": 1}, "e": {"c": 1}, "f": {"a": 1}}
    assert all_cycles(graph) == [["a", "b", "a"], ["c", "d", "e", "c"]]
    found = module_graph([Import("rvlab.p.m", "rvlab.p.n.f", "m.py", 1, "function"),
                          Import("rvlab.p.n", "rvlab.p.m", "n.py", 2, "type_checking")])
    assert all_cycles(found) == [["rvlab.p.m", "rvlab.p.n", "rvlab.p.m"]]


def test_a_handler_named_by_a_string_is_an_import() -> None:
    source = ('h = "rvlab.sim.commands:cmd_scene_list"\n'
              'def f(name):\n'
              '    return f"rvlab.library.commands:cmd_skills_{name}"\n'
              'doc = "see rvlab.sim.commands:cmd_scene_list for the list"\n'
              'x = "rvlab.sim"\n')
    got = {(i.imported, i.scope) for i in imports_of(source, "rvlab.cli", is_package=False)}
    assert got == {("rvlab.sim.commands", "by_name"), ("rvlab.library.commands", "by_name")}, got


def test_the_walk_sees_every_scope_in_rvlab(imports: list[Import]) -> None:
    scopes = {i.scope for i in imports if within(i.imported, "rvlab")}
    assert scopes == set(SCOPES), scopes
