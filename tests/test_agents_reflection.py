"""Reflection parsing and the feedback the next planner attempt receives."""

from __future__ import annotations

from rvlab.agents import reflection as rf
from rvlab.agents.curriculum import TaskProposal
from rvlab.goals.vocabulary import evaluate_all
from test_agents_support import FakeLLM, moved, scene, scripted_settings

PRE = scene()
POST = moved(PRE, cube_red=[0.543, -0.1, 0.025], cube_blue=[0.47, 0.0, 0.025])
TASK = TaskProposal("stack", "Put cube_red on cube_green.", "", [
    {"check": "on_top", "a": "cube_red", "b": "cube_green", "tol": 0.01},
    {"check": "unchanged", "except": ["cube_red"], "tol": 0.01}], 3)
RESULT = {"ok": False, "returned": False, "ended": "raised", "logs": ["start", "placing cube_red"],
          "error": {"type": "KeyError", "message": "'cube_rde'", "line": 7, "skill": "stack_cubes"},
          "pre": PRE, "post": POST, "sim_time_s": 3.0}


def test_parse_reflection_json_prose_and_wrong_types():
    r = rf.parse_reflection('Analysis:\n{"analysis": "a", "root_cause": "b", "suggested_fixes": ["c", "", "d"]}')
    assert (r.analysis, r.root_cause, r.suggested_fixes, r.parsed) == ("a", "b", ["c", "d"], True)
    r = rf.parse_reflection('{"analysis": "a", "root_cause": "b", "suggested_fixes": "use target_z"}')
    assert r.suggested_fixes == ["use target_z"]
    r = rf.parse_reflection('{"analysis": 3, "root_cause": null, "suggested_fixes": 5}')
    assert not r.parsed and r.suggested_fixes == []
    r = rf.parse_reflection("The cube was placed too low.\nUse the top of the lower cube.")
    assert not r.parsed and r.analysis == "The cube was placed too low. Use the top of the lower cube."


def test_state_changes_lists_only_real_moves():
    lines = rf.state_changes(PRE, POST)
    assert lines == ["cube_red: [0.450, -0.200, 0.025] -> [0.543, -0.100, 0.025] (moved 0.137 m, dz +0.000)",
                     "cube_blue: [0.450, 0.000, 0.025] -> [0.470, 0.000, 0.025] (moved 0.020 m, dz +0.000)"]
    assert rf.state_changes(PRE, moved(PRE, cube_red=[0.4505, -0.2, 0.025])) == []


def test_feedback_has_error_line_failed_checks_with_numbers_and_reflection():
    results = evaluate_all(TASK.checks, PRE, POST)
    reflection = rf.Reflection("The cube stayed on the table.", "target_z was not given",
                               ["pass target_z = bottom z + 0.05"])
    text = rf.format_feedback(2, result=RESULT, check_results=results, reflection=reflection)
    assert text.startswith("### Attempt 2 failed")
    assert "Error: KeyError at line 7 (in stack_cubes): 'cube_rde'" in text
    assert "Failed checks:" in text and "z gap 0.0000 (expected 0.0500" in text
    assert "moved: cube_blue by 0.0200 m" in text
    assert "What moved: cube_red:" in text and "Last log lines: start | placing cube_red" in text
    assert "Root cause: target_z was not given" in text and "(1) pass target_z = bottom z + 0.05" in text


def test_feedback_for_code_rejected_before_running():
    text = rf.format_feedback(1, problems=["line 6: unknown object 'cube_rde'; objects are cube_red, box"])
    assert "rejected before running" in text and "unknown object 'cube_rde'" in text and "Error:" not in text


def test_reflector_prompt_and_fallback():
    llm = FakeLLM({"reflection": ["no json, sorry"]})
    out = rf.Reflector(llm, scripted_settings()).reflect(TASK, "def run(robot):\n    return 1\n", RESULT,
                                                         evaluate_all(TASK.checks, PRE, POST))
    prompt = llm.prompts[0][1]
    assert "error: KeyError at line 7 (in stack_cubes): 'cube_rde'" in prompt
    assert "FAIL on_top: cube_red" in prompt and "PASS" not in prompt
    assert "## Logs\nstart\nplacing cube_red" in prompt
    assert llm.prompts[0][2] == rf.REFLECTION_SCHEMA
    assert not out.reflection.parsed and out.reflection.analysis == "no json, sorry"


def test_describe_error_accepts_objects():
    class Err:
        type, message, line, skill = "ValueError", "bad", None, None

    class Res:
        error = Err()
        ended = "raised"
        returned = None

    assert rf.describe_error(Res()) == "ValueError: bad"
    assert "ended: raised" in rf.describe_outcome(Res())


def test_feedback_says_keep_the_moves_when_checks_passed_but_run_failed():
    done = moved(PRE, cube_red=[0.55, -0.1, 0.075])
    results = evaluate_all(TASK.checks, PRE, done)
    assert all(r.passed for r in results)
    raised = dict(RESULT, post=done, error={"type": "IndexError", "message": "list index out of range", "line": 12})
    text = rf.format_feedback(1, result=raised, check_results=results)
    assert "All checks passed." in text
    assert "ended where the task wants, but then run() raised IndexError at line 12" in text
    assert "Keep the moves" in text
    returned_false = dict(RESULT, post=done, ended="returned", returned=False, error=None)
    assert "then run() returned False instead of True" in rf.format_feedback(1, result=returned_false,
                                                                            check_results=results)
    # A failure the checks saw gets no such hint: the moves were wrong there.
    assert "Keep the moves" not in rf.format_feedback(1, result=RESULT, check_results=evaluate_all(TASK.checks, PRE, POST))


STOPPED = {"ok": False, "returned": None, "ended": "stopped", "logs": ["start", "picking cube_red"],
           "error": {"type": "Stopped", "message": "the attempt was stopped by request; the world was restored"},
           "pre": PRE, "post": PRE, "sim_time_s": 1.5}


def test_a_stopped_attempt_is_not_a_code_error_to_the_planner():
    text = rf.format_feedback(1, result=STOPPED)
    assert text.splitlines()[0] == "### Attempt 1 was stopped"
    assert "not an error in the code" in text and "Last log lines: start | picking cube_red" in text
    assert "Error:" not in text and "Stopped:" not in text
    assert rf.describe_outcome(STOPPED) == rf.STOPPED_OUTCOME + "\nsimulated time: 1.5 s"
    # every other ending reads as before (recorded sessions replay these prompts byte for byte)
    assert rf.describe_outcome(RESULT) == ("ended: raised, returned: False\nerror: KeyError at line 7 (in "
                                           "stack_cubes): 'cube_rde'\nsimulated time: 3.0 s")
    assert rf.format_feedback(1, result=RESULT).splitlines()[:3] == [
        "### Attempt 1 failed", "Error: KeyError at line 7 (in stack_cubes): 'cube_rde'",
        "Ended: raised, run returned False"]


def test_the_scripted_reflection_on_a_stopped_attempt_names_no_line_to_fix():
    from rvlab.agents.llm.scripted_answers import reflection_answer

    answer = reflection_answer(rf.build_prompt(TASK, "def run(robot):\n    return True\n", STOPPED))
    assert "fix the line named in the error" not in answer and "stopped by the person" in answer
