"""One attempt parses its skill code once (rvlab.skillcode's model, handed on), plus the sandbox policy's compile.

The planner's mends of run() defaults, the SKILL_METADATA completion, the skill validation and the sandbox's
source check all read the one `SkillCode`; only a rewritten source is read again (it is other text)."""

from __future__ import annotations

import ast

import pytest

from rvlab.agents import planner as pl
from rvlab.agents.curriculum import TaskProposal
from rvlab.agents.decompose import decompose
from test_agents_support import SEED_SKILL, FakeLLM, scene, scripted_settings

OBS = scene()
TASK = TaskProposal("place_red", "Put cube_red at 0.5, 0.1.", "cube_red at 0.5, 0.1",
                    [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01}], 1)
CODE = '''SKILL_METADATA = {"name": "place_cube", "description": "Put a cube at a spot.", "tags": ["place"]}


def run(robot, cube_name="cube_red", target_xy=[0.5, 0.1]):
    return skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=target_xy, target_z=None)
'''


def _count_parses(monkeypatch) -> list[tuple[str, str]]:
    """Every ast.parse of a module, as ('model' or 'compile' (RestrictedPython's), its source)."""
    seen: list[tuple[str, str]] = []
    real = ast.parse

    def counting(source, filename="<unknown>", *args, **kwargs):
        if isinstance(source, str):
            seen.append(("compile" if str(filename).startswith("<skill:") else "model", source))
        return real(source, filename, *args, **kwargs)

    monkeypatch.setattr(ast, "parse", counting)
    return seen


@pytest.mark.parametrize("code, mended", [
    (CODE, False),
    (CODE.replace('"tags": ["place"]', '"tags": "place"'), False),  # metadata completed: a rewritten source
    (CODE.replace("target_xy=[0.5, 0.1]", "target_xy=[0.3, 0.2]"), True),  # a run() default mended
])
def test_one_attempt_parses_its_code_once_per_text_plus_the_compile(monkeypatch, code, mended):
    decomposition = decompose(TASK.checks, OBS)  # its run() line: cube_name, target_xy=[0.5, 0.1], ...
    llm = FakeLLM({"planner": ["```python\n" + code + "```"]})
    seen = _count_parses(monkeypatch)
    result = pl.Planner(llm, scripted_settings()).plan(TASK, OBS, [SEED_SKILL], known_skills=["pick_and_place_cube"],
                                                       decomposition=decomposition)
    assert result.skill.problems == [], result.skill.problems
    assert bool(result.mends) == mended
    written, final = code.strip() + "\n", result.skill.code
    texts = {written, final}  # the reply's code, and its rewrite (mended, completed) when there is one
    assert [src for kind, src in seen if kind == "model" and src in texts] == list(dict.fromkeys([written, final]))
    assert [src for kind, src in seen if kind == "compile"] == [final]  # the policy's compile, of what runs
    assert result.skill.model is not None and result.skill.model.source == result.skill.code
