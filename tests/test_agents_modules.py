"""How rvlab.agents is cut (issue 14, "Tasks as objects"): the proposal, the table layout and typed requests in
modules of their own, one workspace definition, each ladder task one registered object with its scripted plan
registered against it, and no import cycle among the agents' modules (lazy imports included)."""

from __future__ import annotations

import ast
from pathlib import Path

from rvlab.agents import curriculum as cur
from rvlab.agents import ladder, proposal
from rvlab.agents.llm import scripted
from rvlab.goals import table as layout
from rvlab.goals.phrases import requests
from rvlab.sim import scene

AGENTS = Path(__file__).resolve().parent.parent / "rvlab" / "agents"

LADDER_ORDER = [("place_cube_at_spot", 1), ("put_cube_in_box", 2), ("stack_two_cubes", 3), ("line_of_three_cubes", 4),
                ("pyramid_of_three_cubes", 5), ("sort_cubes_by_colour", 6), ("l_shape_of_three_cubes", 6),
                ("square_of_four_cubes", 7), ("staircase_of_cubes", 8)]


def _module(path: Path) -> str:
    parts = list(path.relative_to(AGENTS.parent.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, known: set[str]) -> set[str]:
    """The rvlab.agents modules `path` imports anywhere: at module level, in functions (a lazy import is still a
    dependency, and hid the ladder <-> curriculum circle), under TYPE_CHECKING."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = {f"{node.module}.{a.name}" for a in node.names}
            out.update(n for n in names if n in known)
            if node.module in known and not names & known:
                out.add(node.module)
    return out


def test_no_import_cycle_among_the_agents_lazy_imports_included():
    files = sorted(AGENTS.rglob("*.py"))
    known = {_module(p) for p in files}
    graph = {_module(p): _imports(p, known) - {_module(p)} for p in files}
    seen: dict[str, int] = {}  # 1 visiting, 2 done

    def walk(node: str, path: list[str]) -> None:
        seen[node] = 1
        for nxt in sorted(graph[node]):
            if seen.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(nxt):] + [node, nxt]))
            if nxt not in seen:
                walk(nxt, path + [node])
        seen[node] = 2

    for node in sorted(graph):
        if node not in seen:
            walk(node, [])
    # the ladder needs only the proposal (and the table layout, rvlab.goals.table), never the curriculum that
    # shows it
    assert "rvlab.agents.curriculum" not in graph["rvlab.agents.ladder"]
    assert "rvlab.agents.proposal" in graph["rvlab.agents.ladder"]


def test_one_workspace_definition_from_the_scene():
    assert layout.WORKSPACE_X is scene.WORKSPACE_X and layout.WORKSPACE_Y is scene.WORKSPACE_Y
    assert cur.WORKSPACE_X is scene.WORKSPACE_X and cur.WORKSPACE_Y is scene.WORKSPACE_Y
    for path in AGENTS.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                assert not any(isinstance(t, ast.Name) and t.id.startswith("WORKSPACE_") for t in targets), path


def test_curriculum_keeps_the_names_its_callers_import():
    # rvlab.loop, rvlab.tui, rvlab.headless, rvlab.tasks and tests import these from the curriculum
    assert cur.TaskProposal is proposal.TaskProposal and cur.ProposalResult is proposal.ProposalResult
    assert cur.PROPOSAL_SCHEMA is proposal.PROPOSAL_SCHEMA and cur.task_from_text is proposal.task_from_text
    assert cur.proposal_from_data is proposal.proposal_from_data
    assert cur.free_spots is layout.free_spots and cur.find_layout is layout.find_layout
    assert cur.BOX_WALL == layout.BOX_WALL and cur.FINGER_CLEARANCE == layout.FINGER_CLEARANCE
    assert cur.checks_from_request is requests.checks_from_request and cur.user_task_name is proposal.user_task_name
    assert cur.resolve_object is requests.resolve_object
    for name in ("Curriculum", "ladder_done", "ladder_proposal", "validate_proposal",
                 "parse_proposal", "geometry_problems", "novelty_problems", "build_prompt", "MAX_ASKS"):
        assert hasattr(cur, name), name
    assert all(hasattr(cur, name) for name in cur.__all__)


def test_each_ladder_task_is_one_registered_object():
    assert [(t.name, t.difficulty) for t in ladder.TASKS] == LADDER_ORDER
    assert [name for name, _ in ladder.LADDER] == [name for name, _ in LADDER_ORDER]
    for task in ladder.TASKS:
        assert getattr(ladder, task.name) is task and ladder.task_named(task.name) is task
        assert "Success:" in task.doc and task.required_skills[0] == "pick_and_place_cube"
    assert ladder.task_named("not_a_rung") is None


def test_the_ladder_builds_its_rungs_with_the_registered_name_and_difficulty():
    from test_agents_support import SIX_CUBES, scene as make_scene

    obs = make_scene(SIX_CUBES)
    cubes = ladder._cubes(obs)
    for (name, build), task in zip(ladder.LADDER, ladder.TASKS):
        built = build(obs, cubes, name)
        assert built is not None and built == task.build(obs)
        assert built["name"] == name and built["difficulty"] == task.difficulty
        assert built["required_skills"] == list(task.required_skills)
        assert list(built) == list(proposal.PROPOSAL_SCHEMA["properties"])  # the JSON key order prompts show


def test_every_ladder_task_has_one_scripted_plan_registered_against_it():
    assert list(scripted.PLANS) == [t.name for t in ladder.TASKS]
    source = (AGENTS / "llm" / "scripted.py").read_text()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module == "rvlab.agents.ladder":
            assert not any(a.name.startswith("_") for a in node.names), "scripted imports a private ladder name"
