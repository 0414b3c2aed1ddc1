"""The language policy and the planner's static checks (no worker processes, no physics)."""

from __future__ import annotations

import textwrap

import pytest

from rvlab.sandbox.guards import Budget, OutputSink, StepBudgetExceeded, make_builtins
from rvlab.sandbox.policy import (
    PolicyError,
    accepted_kwargs,
    compile_skill,
    skill_name_of,
    skill_signature,
)
from rvlab.sandbox.validation import validate_skill_source
from rvlab.sandbox.sources import DirectorySkillSource, seed_skills_dir

GOOD = textwrap.dedent('''
    import math

    SKILL_METADATA = {"name": "lift_cube", "description": "Lift a cube a little.", "tags": ["pick"]}

    def run(robot, cube_name="cube_red", height=0.1, **kwargs):
        x, y, z = robot.get_object_position(cube_name)
        robot.move_ee([x, y, z + height])
        return skills.call("close_gripper_skill")
''')

OBJECTS = ["cube_red", "cube_green", "cube_blue", "cube_yellow", "box"]


def problems_of(source: str, **kw) -> list[str]:
    return validate_skill_source(textwrap.dedent(source), **kw)


def test_good_skill_has_no_problems():
    assert validate_skill_source(GOOD, known_objects=OBJECTS, known_skills=["close_gripper_skill"]) == []


@pytest.mark.parametrize("snippet, fragment", [
    ("import os", "only `import math`"),
    ("from subprocess import run as r", "only `import math`"),
    ("class A:\n    pass", "class definitions"),
    ("def g():\n    yield 1", "generators"),
    ("x = type(1)", "'type' is not available"),
    ("x = open('/etc/passwd')", "'open' is not available"),
    ("raise SystemExit", "'SystemExit' is not available"),
    ("try:\n    pass\nexcept BaseException:\n    pass", "'BaseException' is not available"),
    ("x = (1).__class__", "starts with \"_\""),
    ("x = __import__('os')", "starts with \"_\""),
    ("g = (i for i in [1])\nf = g.gi_frame", "gi_frame"),
    ("x = eval('1')", "Eval calls are not allowed"),
    ("def f():\n    global y\n    y = 1", "`global` is not allowed"),
])
def test_policy_rejects_with_a_reason_and_line(snippet, fragment):
    with pytest.raises(PolicyError) as info:
        compile_skill(snippet + "\ndef run(robot):\n    return True\n")
    assert fragment in str(info.value)
    assert info.value.line is not None


def test_binding_a_forbidden_name_locally_is_allowed():
    compile_skill("def run(robot):\n    type = 'box'\n    return type\n")


def test_syntax_error_is_a_policy_error_with_line():
    with pytest.raises(PolicyError) as info:
        compile_skill("def run(robot):\n    return (\n")
    assert info.value.line is not None


def test_deeply_nested_source_does_not_crash_the_compiler():
    with pytest.raises(PolicyError):
        compile_skill("x = " + "(" * 5000 + "1" + ")" * 5000)


def run_in_process(source: str, budget: int = 10_000, **kwargs):
    """Execute compiled skill code in this process with the real guards (no robot), for guard unit tests."""
    b = Budget(budget)
    namespace = {"__builtins__": make_builtins(b, OutputSink(lambda t: None, 1000))}
    exec(compile_skill(textwrap.dedent(source), "unit"), namespace)
    return namespace["run"](None, **kwargs), b


def test_step_budget_survives_bare_except():
    source = '''
    def run(robot):
        n = 0
        while True:
            try:
                while True:
                    n += 1
            except:
                n += 1
    '''
    with pytest.raises(StepBudgetExceeded, match="infinite loop"):
        run_in_process(source)


def test_step_budget_survives_finally_return():
    with pytest.raises(StepBudgetExceeded):
        run_in_process("def run(robot):\n    try:\n        while True:\n            pass\n    finally:\n        return 1\n")


def test_comprehension_and_lambda_iterations_are_counted():
    with pytest.raises(StepBudgetExceeded):
        run_in_process("def run(robot):\n    return [i for i in range(10**9)]\n")
    with pytest.raises(StepBudgetExceeded):
        run_in_process("def run(robot):\n    return any(map(lambda x: False, range(10**9)))\n")


def test_normal_code_runs_under_the_guards():
    source = '''
    import math
    from math import sqrt as root, pi
    def run(robot, n=5):
        total = 0
        pairs = [(i, i * i) for i in range(n)]
        for a, b in pairs:
            total += b
        d = {"k": [1, 2]}
        d["k"].append(3)
        s = sorted(d["k"], reverse=True)
        return (total, s, round(math.sqrt(16)), f"{n:03d}", "%.1f" % 2.5, max(s), getattr(d, "get")("k"),
                root(9.0), round(pi, 2))
    '''
    value, budget = run_in_process(source)
    assert value == (30, [3, 2, 1], 4, "005", "2.5", 3, [1, 2, 3], 3.0, 3.14)
    assert 0 < budget.steps < 100


def test_accepted_kwargs_and_signature():
    assert accepted_kwargs("def run(robot, a=1, b='x'):\n    pass\n") == {"a": "1", "b": "'x'"}
    assert accepted_kwargs("def run(robot, a=1, **kwargs):\n    pass\n") is None
    assert accepted_kwargs("def run(robot, a, *, k=2):\n    pass\n") == {"a": "<required>", "k": "2"}
    sig = skill_signature("def run(robot, a, b=2):\n    pass\n")
    assert sig.required == ["a"] and sig.describe() == "a, b=2"
    with pytest.raises(ValueError):
        accepted_kwargs("x = 1\n")


def test_skill_name_of():
    assert skill_name_of(GOOD) == "lift_cube"
    assert skill_name_of("def run(robot): pass", "fallback") == "fallback"


def test_validation_finds_each_problem():
    source = '''
    SKILL_METADATA = {"name": "bad", "tags": "x"}
    def run(robot, cube, height=0.1, target="cube_purple"):
        robot.fly()
        robot.get_object_position("cube_pink")
        robot.get_object_pose(target)
        skills.call("no_such_skill")
        skills.call("approach_object", object_name="cube_red", speed=3)
        skills.launch()
        return True
    '''
    found = problems_of(source, known_objects=OBJECTS, known_skills=["approach_object"],
                        skill_kwargs=lambda name: {"object_name": "'cube_red'", "height": "0.08"})
    text = "\n".join(found)
    assert "SKILL_METADATA['description']" in text
    assert "SKILL_METADATA['tags']" in text
    assert "parameter 'cube' of run() has no default" in text
    assert "robot has no method 'fly'" in text
    assert "unknown object 'cube_pink'" in text
    assert "robot.get_object_pose('cube_purple') (the default of parameter 'target'): unknown object" in text
    assert "no stored skill named 'no_such_skill'" in text
    assert "does not accept 'speed'" in text
    assert "skills has no method 'launch'" in text


def test_validation_missing_metadata_and_run():
    found = problems_of("x = 1\n")
    assert any("missing SKILL_METADATA" in p for p in found)
    assert any("missing `def run(robot, **kwargs)`" in p for p in found)


def test_validation_reports_policy_errors():
    found = problems_of(GOOD.replace("import math", "import os"))
    assert any("only `import math`" in p and p.startswith("line 2") for p in found)


def test_known_skills_mapping_supplies_kwargs():
    source = GOOD.replace('skills.call("close_gripper_skill")', 'skills.call("close_gripper_skill", force=1)')
    found = validate_skill_source(source, known_skills={"close_gripper_skill": {"steps": "200"}})
    assert any("does not accept 'force'" in p for p in found)
    # a callee with **kwargs (None) accepts anything
    assert validate_skill_source(source, known_skills={"close_gripper_skill": None}) == []


def test_seed_skills_pass_validation():
    seeds = DirectorySkillSource(seed_skills_dir())
    assert seeds.names(), "the repository's skills/ directory should hold seed skills"
    for name in seeds.names():
        source = seeds.source(name)
        assert validate_skill_source(source, known_objects=OBJECTS, known_skills=seeds.names()) == [], name
        assert skill_name_of(source) == name
