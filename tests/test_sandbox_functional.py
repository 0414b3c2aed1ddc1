"""The sandbox doing its real job: skills that work, composition, kwargs, hooks, stop, crashes, the pool."""

from __future__ import annotations

import json
import math
import os
import signal
import textwrap
import threading

import pytest

from rvlab.config import SandboxSettings
from rvlab.sandbox.runner import SandboxRunner, default_wall_timeout
from rvlab.sandbox.sources import ChainSkillSource, DirectorySkillSource, MappingSkillSource, seed_skills_dir

SETTINGS = SandboxSettings(wall_timeout_s=30.0, sim_budget_s=60.0, cpu_limit_s=10, memory_limit_mb=400,
                           step_budget=500_000, max_output_chars=5_000, max_call_depth=8)


def dedent(text: str) -> str:
    return textwrap.dedent(text).lstrip()


@pytest.fixture(scope="module")
def world():
    from rvlab.sim.world import World

    w = World("tabletop")
    yield w
    w.close()


@pytest.fixture(scope="module")
def stored():
    extra = MappingSkillSource({
        "lift_height": dedent('''
            def run(robot, height=0.12, **kwargs):
                robot.log("lift_height got " + str(sorted(kwargs)))
                return height
        '''),
        "raiser": dedent('''
            def run(robot):
                x = 1
                raise ValueError("callee failed on purpose")
        '''),
    })
    return ChainSkillSource([extra, DirectorySkillSource(seed_skills_dir())])


@pytest.fixture(scope="module")
def runner(world, stored):
    r = SandboxRunner(world, SETTINGS, stored)
    yield r
    r.close()


@pytest.fixture(autouse=True)
def fresh_world(world):
    world.reset()


def distance_xy(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


def test_pick_and_place_skill_succeeds_through_the_sandbox(world, runner):
    source = (seed_skills_dir() / "pick_and_place_cube.py").read_text()
    result = runner.run(source, {"cube_name": "cube_red", "target_xy": [0.35, 0.15]})
    assert result.ok and result.ended == "returned" and result.returned is True, (result.error, result.logs)
    assert result.skill == "pick_and_place_cube"
    final = result.post["objects"]["cube_red"]["position"]
    assert distance_xy(final, [0.35, 0.15]) < 0.01
    assert abs(final[2] - 0.025) < 0.01
    assert result.pre["objects"]["cube_red"]["position"] != final
    assert not result.restored  # a returned attempt leaves the world as the skill left it
    assert world.observation()["objects"]["cube_red"]["position"] == final
    assert result.sim_time_s > 1.0 and result.calls > 5
    json.dumps(result.to_dict())  # the whole result is plain data


def test_composition_stacks_a_cube_with_a_stored_skill(runner):
    source = dedent('''
        SKILL_METADATA = {"name": "stack_green_on_blue", "description": "stack", "tags": ["stack"]}

        def run(robot, top="cube_green", bottom="cube_blue"):
            if not skills.has("pick_and_place_cube"):
                return False
            x, y, z = robot.get_object_position(bottom)
            ok = skills.call("pick_and_place_cube", cube_name=top, target_xy=[x, y], target_z=z + 0.05)
            robot.log("stacked: " + str(ok) + "; skills known: " + str(len(skills.list())))
            return ok
    ''')
    result = runner.run(source)
    assert result.ok, (result.error, result.logs)
    green = result.post["objects"]["cube_green"]["position"]
    blue = result.post["objects"]["cube_blue"]["position"]
    assert distance_xy(green, blue) < 0.01 and abs(green[2] - blue[2] - 0.05) < 0.01
    assert any(line.startswith("stacked: True") for line in result.logs)


def test_kwargs_defaults_and_overrides(runner):
    source = dedent('''
        def run(robot, a=1, b="two", c=(3, 4), d=None):
            return [a, b, list(c), d]
    ''')
    assert runner.run(source).returned == [1, "two", [3, 4], None]
    assert runner.run(source, {"b": "B", "d": 0.5}).returned == [1, "B", [3, 4], 0.5]
    bad = runner.run(source, {"e": 1})
    assert bad.ended == "raised" and bad.error.type == "SkillCallError" and "a=1, b='two'" in bad.error.message


def test_required_kwarg_missing_is_a_clear_error(runner):
    result = runner.run("def run(robot, cube_name):\n    return cube_name\n")
    assert result.error.type == "SkillCallError" and "needs keyword argument(s) 'cube_name'" in result.error.message
    assert runner.run("def run(robot, cube_name):\n    return cube_name\n", {"cube_name": "x"}).returned == "x"


def test_callee_defaults_and_var_kwargs(runner):
    source = dedent('''
        def run(robot):
            return [skills.call("lift_height"), skills.call("lift_height", height=0.3, anything=1)]
    ''')
    result = runner.run(source)
    assert result.returned == [0.12, 0.3]
    assert "lift_height got ['anything']" in result.logs


def test_callee_error_names_the_callee_and_its_line(runner):
    result = runner.run("def run(robot):\n    return skills.call('raiser')\n", skill_name="caller")
    assert result.ended == "raised" and result.error.type == "ValueError"
    assert result.error.skill == "raiser" and result.error.line == 3
    assert "callee failed on purpose" in result.error.message


def test_caught_robot_error_lets_the_skill_continue(runner):
    source = dedent('''
        def run(robot):
            try:
                robot.get_object_position("cube_purple")
            except RobotAPIError as exc:
                robot.log("recovered: " + str(exc)[:40])
            return robot.get_object_position("cube_red")
    ''')
    result = runner.run(source)
    assert result.ok and len(result.returned) == 3
    assert result.logs[0].startswith("recovered: robot.get_object_position")


def test_returning_false_is_not_ok_and_not_restored(world, runner):
    result = runner.run("def run(robot):\n    robot.move_ee([0.4, 0.1, 0.3])\n    return False\n")
    assert result.ended == "returned" and not result.ok and not result.restored
    assert result.post["ee_position"] != result.pre["ee_position"]


@pytest.mark.parametrize("value", ['float("nan")', 'float("inf")', '[1.0, float("-inf")]',
                                   '{"ok": True, "error": [0.1, float("nan")]}'])
def test_a_non_finite_number_in_the_result_is_not_success(runner, value):
    # bool(float("nan")) is True: a skill whose arithmetic went wrong must not read as ok
    result = runner.run(f"def run(robot):\n    return {value}\n")
    assert result.ended == "returned" and result.error is None and not result.ok
    assert runner.run("def run(robot):\n    return {'ok': True, 'error': 0.004}\n").ok  # finite: still ok


def test_hooks_see_logs_and_frames_in_order(runner):
    logs, frames = [], []
    source = dedent('''
        def run(robot):
            print("starting", 1)
            robot.move_ee([0.45, 0.05, 0.30])
            robot.log("moved")
            robot.open_gripper(0.05)
            return True
    ''')
    result = runner.run(source, on_log=logs.append, on_frame=frames.append)
    assert result.ok
    assert logs == ["starting 1", "moved"] == result.logs
    assert len(frames) == 2 and all("ee_position" in f for f in frames)
    assert abs(frames[0]["ee_position"][2] - 0.30) < 0.005


def test_stop_from_another_thread_kills_and_restores(world, runner):
    started = threading.Event()
    before = world.exact_state()

    def on_log(line: str) -> None:
        started.set()

    def stopper() -> None:
        started.wait(10)
        runner.stop()

    source = "def run(robot):\n    robot.move_ee([0.4, 0.1, 0.3])\n    robot.log('go')\n    while True:\n        robot.wait(1)\n"
    thread = threading.Thread(target=stopper)
    thread.start()
    result = runner.run(source, on_log=on_log)
    thread.join()
    assert result.ended == "stopped" and result.error.type == "Stopped" and result.restored
    assert world.exact_state() == before
    assert runner.run("def run(robot):\n    return 1\n").ok


def test_worker_killed_from_outside_is_a_crash_and_recovers(world, runner):
    before = world.exact_state()

    def on_log(line: str) -> None:
        os.killpg(runner.last_worker_pid, signal.SIGKILL)

    source = "def run(robot):\n    robot.move_ee([0.4, 0.1, 0.3])\n    robot.log('now')\n    while True:\n        robot.wait(1)\n"
    result = runner.run(source, on_log=on_log)
    assert result.ended == "worker_crash" and "SIGKILL" in result.error.message
    assert world.exact_state() == before
    assert runner.run("def run(robot):\n    return 2\n").returned == 2


def test_the_wall_limit_is_the_skills_and_a_slow_worker_start_does_not_use_it(runner, monkeypatch):
    """A worker that takes longer to start than the limit (a loaded machine) still gives the skill its whole
    limit: a quick skill returns, a spinning one ends on the wall limit, neither as a worker that did not start."""
    from rvlab.sandbox.process import WorkerProcess

    started = WorkerProcess.wait_ready

    def slow_start(self, timeout):
        import time

        time.sleep(0.8)
        return started(self, timeout)

    monkeypatch.setattr(WorkerProcess, "wait_ready", slow_start)
    quick = runner.run("def run(robot):\n    return 5\n", timeout_s=0.5)
    assert quick.ended == "returned" and quick.returned == 5
    spin = runner.run("def run(robot):\n    while True:\n        robot.get_ee_position()\n", timeout_s=0.5)
    assert spin.ended == "wall_timeout" and spin.restored


def test_wall_timeout_default_is_above_the_sim_budget():
    assert default_wall_timeout(SandboxSettings(sim_budget_s=120.0)) > 120.0
    assert default_wall_timeout(SandboxSettings(wall_timeout_s=7.5)) == 7.5


def test_bad_kwargs_are_rejected_before_running(runner):
    with pytest.raises(TypeError):
        runner.run("def run(robot):\n    return 1\n", {"x": object()})


def test_source_too_large_is_a_compile_error(runner):
    result = runner.run("x = 1\n" * 100_000)
    assert result.ended == "compile_error" and result.restored


def test_warm_pool_keeps_one_spare_and_close_kills_it(world):
    with SandboxRunner(world, SETTINGS) as r:
        assert r.run("def run(robot):\n    return 3\n").returned == 3
        spare = r.pool._spare
        assert spare is not None and spare.alive()
        assert r.run("def run(robot):\n    return 4\n").returned == 4
        assert r.pool.spawned == 3  # one per attempt plus the spare
        spare = r.pool._spare
    assert spare.exit is not None  # closed and reaped
    with pytest.raises(RuntimeError):
        r.run("def run(robot):\n    return 5\n")


def test_core_sandbox_modules_do_not_import_ui_or_sim_in_the_worker():
    import subprocess
    import sys

    code = ("import sys, rvlab.sandbox.worker, rvlab.sandbox.runner, rvlab.sandbox.commands; "
            "print(','.join(m for m in ('textual', 'rich', 'pybullet', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == ""


def test_math_is_available_without_import(tmp_path):
    """Skills may use `math`; it is pre-bound (a fresh copy), so a forgotten import is not an error."""
    from rvlab.sandbox.runner import SandboxRunner
    from rvlab.sim.world import World

    source = ('SKILL_METADATA = {"name": "m", "description": "d", "tags": []}\n'
              'def run(robot):\n    return math.hypot(3, 4) == 5.0 and math.pi > 3\n')
    with World("tabletop") as world, SandboxRunner(world) as runner:
        result = runner.run(source, {}, "m")
    assert result.ok and result.returned is True
