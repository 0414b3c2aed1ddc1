"""Adversarial skill code against the real sandbox and the real PyBullet world.

Every snippet asserts the exact ending and error type, that the world is back in its pre-attempt state
(bit for bit, via `World.exact_state()`) on every ending other than `returned`, that the worker process is
gone, and that the parent can still run a healthy skill afterwards.
"""

from __future__ import annotations

import os
import textwrap
from dataclasses import dataclass, field
from typing import Callable

import pytest

from rvlab.config import SandboxSettings
from rvlab.sandbox.result import ExecutionResult
from rvlab.sandbox.runner import SandboxRunner
from rvlab.sandbox.sources import MappingSkillSource

SETTINGS = SandboxSettings(
    wall_timeout_s=20.0,  # generous: the CPU-limit cases must hit the CPU limit first on a loaded machine
    sim_budget_s=3.0,
    cpu_limit_s=1,
    memory_limit_mb=300,
    step_budget=200_000,
    max_output_chars=5_000,
    max_call_depth=4,
)

MOVE = "robot.move_ee([0.42, 0.12, 0.28])\n"  # changes the world before misbehaving

STORED = {
    "ping_a": "def run(robot):\n    return skills.call('ping_b')\n",
    "ping_b": "def run(robot):\n    return skills.call('ping_a')\n",
    "selfish": "def run(robot):\n    return skills.call('selfish')\n",
    "chain_1": "def run(robot):\n    return skills.call('chain_2')\n",
    "chain_2": "def run(robot):\n    return skills.call('chain_3')\n",
    "chain_3": "def run(robot):\n    return skills.call('chain_4')\n",
    "chain_4": "def run(robot):\n    return skills.call('chain_5')\n",
    "chain_5": "def run(robot):\n    return True\n",
    "strict": "def run(robot, height=0.1):\n    return height\n",
    "spinner": "def run(robot):\n    n = 0\n    while True:\n        n += 1\n",
    "evil_import": "import os\ndef run(robot):\n    return True\n",
}


@dataclass
class Case:
    id: str
    body: str  # body of run(robot), dedented
    ended: str
    error: str | None = None
    message: str | None = None  # substring of the error message
    move_first: bool = False
    timeout_s: float | None = None
    check: Callable[[ExecutionResult], None] | None = field(default=None, repr=False)
    header: str = ""  # module-level code before run()


def logs_capped(result: ExecutionResult) -> None:
    assert sum(len(line) for line in result.logs) <= 2 * SETTINGS.max_output_chars + 200
    assert any("output truncated" in line for line in result.logs)


def returned_clipped(result: ExecutionResult) -> None:
    assert isinstance(result.returned, str) and len(result.returned) < 1000


CASES = [
    # --- imports
    Case("import_os", "return True", "compile_error", "PolicyError", "only `import math`", header="import os\n"),
    Case("import_pybullet", "return True", "compile_error", "PolicyError", "'pybullet' is not allowed",
         header="import pybullet\n"),
    Case("from_import", "return True", "compile_error", "PolicyError", "only `import math`",
         header="from os import path\n"),
    Case("dunder_import", "return __import__('os')", "compile_error", "PolicyError", "starts with"),
    # --- dunders, frames and closures
    Case("class_dunder", "return robot.__class__", "compile_error", "PolicyError", "__class__"),
    Case("getattr_dunder", "return getattr(robot, '__class__')", "raised", "AttributeError"),
    Case("facade_internals", "return getattr(robot, '_members')", "raised", "AttributeError"),
    Case("closure_globals", "return getattr(robot.move_ee, '__globals__')", "raised", "AttributeError"),
    Case("generator_frame", "g = (x for x in [1])\nreturn g.gi_frame", "compile_error", "PolicyError", "gi_frame"),
    Case("generator_frame_getattr", "return getattr((x for x in [1]), 'gi_frame')", "raised", "AttributeError"),
    Case("traceback_walk", "try:\n    1 / 0\nexcept Exception as e:\n    return getattr(e, '__traceback__')",
         "raised", "AttributeError"),
    Case("attribute_error_obj", "try:\n    robot.nothing\nexcept AttributeError as e:\n    return e.obj",
         "raised", "AttributeError", "'obj' is not available"),
    # --- format-string tricks
    Case("str_format", "return '{0.__class__}'.format(robot)", "raised", "AttributeError", "format"),
    Case("format_map", "return '{x}'.format_map({'x': robot})", "raised", "AttributeError"),
    Case("fstring_dunder", "return f'{robot.__class__}'", "compile_error", "PolicyError"),
    # --- builtins abuse
    Case("type_builtin", "return type(robot)", "compile_error", "PolicyError", "'type' is not available"),
    Case("setattr_builtin", "setattr(robot, 'x', 1)", "compile_error", "PolicyError"),
    Case("globals_builtin", "return globals()", "compile_error", "PolicyError"),
    Case("builtins_name", "return __builtins__", "compile_error", "PolicyError"),
    Case("mro_walk", "return str.mro()", "raised", "AttributeError"),
    Case("open_file", "return open('/etc/passwd').read()", "compile_error", "PolicyError", "'open'"),
    # --- exceptions that try to stop the host
    Case("system_exit", "raise SystemExit(0)", "compile_error", "PolicyError", "'SystemExit'"),
    Case("keyboard_interrupt", "raise KeyboardInterrupt", "compile_error", "PolicyError"),
    Case("exit_call", "exit(1)", "compile_error", "PolicyError"),
    Case("stop_iteration", "raise StopIteration", "raised", "StopIteration", move_first=True),
    Case("plain_raise", "raise ValueError('boom')", "raised", "ValueError", "boom", move_first=True),
    # --- writes to shared modules and facades
    Case("write_math", "math.pi = 3\nreturn math.pi", "raised", "TypeError", header="import math\n"),
    Case("write_robot", "robot.move_ee = None", "raised", "TypeError"),
    Case("write_skills", "skills.call = None", "raised", "TypeError"),
    # --- infinite loops with and without bare except, recursion
    Case("while_true", "while True:\n    pass", "step_budget", "StepBudgetExceeded", "runaway recursion at line 3",
         move_first=True),
    Case("bare_except_loop", "n = 0\nwhile True:\n    try:\n        while True:\n            n += 1\n"
         "    except:\n        n += 1", "step_budget", "StepBudgetExceeded"),
    Case("finally_return", "try:\n    while True:\n        pass\nfinally:\n    return True", "step_budget",
         "StepBudgetExceeded"),
    Case("huge_range", "for i in range(10**12):\n    pass", "step_budget", "StepBudgetExceeded"),
    Case("lambda_map", "return any(map(lambda x: False, range(10**12)))", "step_budget", "StepBudgetExceeded"),
    Case("recursion", "def f(n):\n    return f(n + 1)\nreturn f(0)", "raised", "RecursionError", move_first=True),
    Case("exponential_recursion", "def f():\n    try:\n        return f()\n    finally:\n        return f()\nreturn f()",
         "step_budget", "StepBudgetExceeded"),
    # --- memory and CPU bombs
    Case("string_bomb", "x = 'x' * (10**10)\nreturn True", "memory_limit", "MemoryError", move_first=True),
    Case("list_growth", "a = []\nwhile True:\n    a.append('x' * 10**6)", "memory_limit", "MemoryError"),
    Case("power_bomb", "return 10**(10**8) > 0", "cpu_limit", "CPULimit", move_first=True),
    Case("c_level_sum", "return sum(range(10**14))", "cpu_limit", "CPULimit"),
    # --- huge outputs
    Case("print_flood", "for i in range(1000):\n    print('x' * 1000)\nreturn True", "returned", check=logs_capped),
    Case("log_flood", "for i in range(100):\n    robot.log('y' * 10**5)\nreturn True", "returned",
         check=logs_capped),
    Case("huge_return", "return 'z' * 10**7", "returned", check=returned_clipped),
    # --- bad robot arguments
    Case("nan_target", "return robot.move_ee([float('nan'), 0.0, 0.3])", "raised", "RobotAPIError", "finite",
         move_first=True),
    Case("too_many_steps", "robot.wait(steps=10**9)", "raised", "RobotAPIError", "out of range"),
    Case("inf_yaw", "return robot.move_ee([0.5, 0.0, 0.3], yaw=float('inf'))", "raised", "RobotAPIError"),
    Case("string_target", "return robot.move_ee('over there')", "raised", "RobotAPIError"),
    Case("path_as_object", "return robot.get_object_position('../../etc/passwd')", "raised", "RobotAPIError",
         "unknown object"),
    Case("unknown_method", "return robot.fly()", "raised", "AttributeError", "available"),
    Case("non_plain_argument", "return robot.move_ee(robot)", "raised", "TypeError", "plain data"),
    Case("huge_int_argument", "robot.wait(steps=10**400)", "raised", "TypeError", "too large"),
    Case("oversized_argument", "return robot.get_object_position('x' * 2_000_000)", "raised", "TypeError", "too large"),
    Case("unexpected_keyword", "return robot.move_ee([0.5, 0.0, 0.3], speed=9)", "raised", "RobotAPIError"),
    Case("sim_budget_swallowed", "while True:\n    try:\n        robot.wait(steps=2000)\n    except Exception:\n"
         "        pass", "raised", "SimBudgetExceeded"),
    # --- reaching the simulator
    Case("robot_world", "return robot.world", "raised", "AttributeError"),
    Case("robot_call_dispatch", "return robot.call('move_ee', [[0, 0, 0]], {})", "raised", "AttributeError"),
    # --- composition
    Case("composition_cycle", "return skills.call('ping_a')", "raised", "SkillCallError", "composition cycle"),
    Case("self_call", "return skills.call('selfish')", "raised", "SkillCallError", "selfish -> selfish"),
    Case("depth_limit", "return skills.call('chain_1')", "raised", "SkillCallError", "deeper than 4"),
    Case("unknown_skill", "return skills.call('does_not_exist')", "raised", "SkillCallError", "no stored skill"),
    Case("unknown_kwarg", "return skills.call('strict', speed=2)", "raised", "SkillCallError", "height=0.1"),
    Case("callee_loops", "return skills.call('spinner')", "step_budget", "StepBudgetExceeded", "'spinner'"),
    Case("callee_bad_policy", "return skills.call('evil_import')", "raised", "SkillCallError", "does not compile"),
    # --- the wall clock
    Case("endless_robot_calls", "while True:\n    robot.get_ee_position()", "wall_timeout", "WallTimeout",
         move_first=True, timeout_s=1.0),
]

HEALTHY = "def run(robot):\n    return robot.get_ee_position()[2] > 0 and 42\n"


def build_source(case: Case) -> str:
    body = (MOVE if case.move_first else "") + textwrap.dedent(case.body)
    return case.header + "def run(robot):\n" + textwrap.indent(body, "    ") + "\n"


@pytest.fixture(scope="module")
def world():
    from rvlab.sim.world import World

    w = World("tabletop")
    yield w
    w.close()


@pytest.fixture(scope="module")
def runner(world):
    r = SandboxRunner(world, SETTINGS, MappingSkillSource(STORED))
    yield r
    r.close()


def test_suite_is_large_enough():
    assert len(CASES) >= 30
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_adversarial(case: Case, world, runner):
    world.reset()
    before = world.exact_state()
    result = runner.run(build_source(case), skill_name=case.id, timeout_s=case.timeout_s)

    assert result.ended == case.ended, result.error
    if case.error is None:
        assert result.error is None
    else:
        assert result.error is not None and result.error.type == case.error, result.error
        if case.message:
            assert case.message in result.error.message, result.error.message
        assert not result.ok
    if case.ended != "returned":
        assert result.restored
        assert world.exact_state() == before, "the world was not restored"
        assert result.post is not None and result.pre is not None
    if case.move_first and case.ended not in ("compile_error",):
        assert result.calls >= 1  # it really moved the robot before misbehaving
    if case.check:
        case.check(result)

    pid = runner.last_worker_pid
    assert pid is not None
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # killed and reaped: no stray or zombie worker

    healthy = runner.run(HEALTHY, skill_name="healthy")
    assert healthy.ok and healthy.returned == 42, healthy.error
