"""Skill code that used to slip through or kill the worker: missing attributes evaluated to None (RestrictedPython's
safer_getattr defaults to None), results too big or too deep to send back crashed the worker, and lone surrogates
in a skill's output broke every writer downstream. Real sandbox worker, real world."""

from __future__ import annotations

import textwrap
from typing import Iterator

import pytest
from test_sandbox_policy import run_in_process

from rvlab.config import SandboxSettings
from rvlab.sandbox.policy import PolicyError, compile_skill
from rvlab.sandbox.runner import SandboxRunner

SETTINGS = SandboxSettings(wall_timeout_s=30.0, sim_budget_s=3.0, cpu_limit_s=5, memory_limit_mb=400,
                           step_budget=500_000, max_output_chars=5_000)


@pytest.fixture(scope="module")
def runner() -> Iterator[SandboxRunner]:
    from rvlab.sim.world import World

    world = World("tabletop", seed=0)
    with SandboxRunner(world, SETTINGS) as r:
        yield r
    world.close()


def skill(body: str) -> str:
    return "def run(robot):\n" + textwrap.indent(textwrap.dedent(body).strip("\n"), "    ") + "\n"


# ---- missing attributes raise, with the helpful message --------------------------------------------------


@pytest.mark.parametrize("body, needle", [
    ("return robot.get_observation().ee_position", "it is a key of this dict: write ['ee_position']"),
    ("return [1, 2].lenght", "'list' object has no attribute 'lenght'; use len(...)"),
    ("return [1, 2].apend(3)", "did you mean 'append'?"),
    ("return math.sqr(4)", "module 'math' has no attribute 'sqr'; did you mean 'sqrt'"),
])
def test_a_missing_attribute_raises_attribute_error_in_the_sandbox(runner: SandboxRunner, body: str,
                                                                   needle: str) -> None:
    result = runner.run(skill(body), skill_name="probe")
    assert result.ended == "raised" and result.error is not None
    assert result.error.type == "AttributeError" and needle in result.error.message, result.error


def test_getattr_with_a_default_and_hasattr_see_missing_attributes() -> None:
    value, _ = run_in_process("def run(robot):\n    return getattr([1], 'nope', 5), hasattr([1], 'nope'), "
                              "hasattr([1], 'append'), getattr({'a': 1}, 'get')('a')\n")
    assert value == (5, False, True, 1)
    with pytest.raises(AttributeError, match="no attribute 'x'"):
        run_in_process("def run(robot):\n    return (1.5).x\n")


# ---- results that cannot be sent back are an error for the author, never a crash -------------------------


@pytest.mark.parametrize("body", [
    "return 10**5000",
    "return [10**5000]",
    "x = []\nfor i in range(3000):\n    x = [x]\nreturn x",
    "d = {}\nfor i in range(3000):\n    d = {'k': d}\nreturn d",
])
def test_unrepresentable_results_come_back_as_a_clear_error(runner: SandboxRunner, body: str) -> None:
    result = runner.run(skill(body), skill_name="probe")
    assert result.ended == "raised", (result.ended, result.error)
    assert result.error is not None and result.error.type == "ResultError"
    assert "cannot be sent back" in result.error.message and "return True" in result.error.message
    assert runner.run(skill("return True")).ok  # the runner goes on


def test_a_non_plain_result_still_comes_back_as_its_repr(runner: SandboxRunner) -> None:
    result = runner.run(skill("return {1, 2}"), skill_name="probe")
    assert result.ended == "returned" and result.returned == "{1, 2}"


# ---- lone surrogates from a skill are escaped on the way out -------------------------------------------------


def test_lone_surrogates_in_output_and_errors_are_escaped(runner: SandboxRunner) -> None:
    result = runner.run(skill('print("bad \\ud800 text")\nrobot.log("log \\udfff")\nreturn True'), skill_name="probe")
    assert result.ok and "bad \\ud800 text" in result.logs and "log \\udfff" in result.logs
    failed = runner.run(skill('raise ValueError("boom \\ud800")'), skill_name="probe")
    assert failed.ended == "raised" and "boom \\ud800" in failed.error.message
    for text in result.logs + [failed.error.message]:
        text.encode("utf-8")


def test_a_lone_surrogate_in_the_code_itself_is_refused_with_its_line() -> None:
    with pytest.raises(PolicyError) as info:
        compile_skill("def run(robot):\n    return '\ud800'\n", "probe")
    (line, message), = info.value.problems
    assert line == 2 and "U+D800, a lone surrogate" in message


# ---- the soak benchmark's own plumbing (the 1,000-attempt run is `rvlab bench soak`, not a test) ----------


def test_the_soak_bench_runs_every_case_once_with_its_expected_ending() -> None:
    from rvlab.bench.soak import CASES, format_report, run_soak

    report = run_soak(attempts=len(CASES), seed=3)
    assert report.attempts == len(CASES) and set(report.by_case) == {c.name for c in CASES}
    assert report.crashes == 0 and report.unexpected == [] and report.not_restored == 0
    assert report.leaked_processes == 0 and report.leaked_fds <= 0 and report.live_workers_seen == 0
    assert "meets targets:" in format_report(report) and report.to_dict()["attempts"] == len(CASES)
