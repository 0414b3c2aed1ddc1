"""Pilot tests of the lab driving the real learning loop: the real world, sandbox, library and run recorder,
with the scripted backend (a deterministic offline stand-in for the LLM) and a temporary home."""

from __future__ import annotations

import time

import pytest

from rvlab.config import Settings
from rvlab.tui.app import LabApp
from rvlab.tui.screens.dialogs import ConfirmModal, ProblemModal
from test_tui_support import async_test, click_when_shown, wait_for

pytest.importorskip("pybullet")

SIZE = (160, 48)


def real_app(tmp_path, **settings):
    s = Settings()
    s.home = str(tmp_path / "home")
    s.llm.backend = "scripted"
    s.sim.realtime = 0.0
    s.loop.tasks = 1
    for key, value in settings.items():
        obj = s
        parts = key.split("__")
        for p in parts[:-1]:
            obj = getattr(obj, p)
        setattr(obj, parts[-1], value)
    return LabApp(s)


async def stage(pilot, app, kind, timeout=60.0):
    await wait_for(pilot, lambda: app.lab.stage == kind, timeout, what=f"the loop to ask for the {kind}")


def log_text(app) -> str:
    return "\n".join(app.lab.log_view.lines_text)


@async_test
async def test_proposal_to_stored_skill_found_by_search(tmp_path):
    # auto with no server answering: the lab says it uses the scripted stand-in, then works offline
    app = real_app(tmp_path, llm__backend="auto", llm__ollama_host="http://127.0.0.1:9")
    async with app.run_test(size=SIZE) as pilot:
        await stage(pilot, app, "proposal")
        assert any("scripted" in n.message for n in app._notifications)
        lab = app.lab
        proposal = lab.task_card.proposal
        assert proposal["checks"] and "waiting for you" in lab.status.text
        await wait_for(pilot, lambda: lab.world.strips, 30, what="the scene's camera image")
        await pilot.press("a")
        await stage(pilot, app, "code")
        code = lab.code.code
        assert "def run(robot" in code and lab.code.editable
        # edit: a log line at the top of run(), typed like a person would
        run_line = next(i for i, line in enumerate(code.splitlines()) if line.startswith("def run("))
        await pilot.press("e")
        lab.code.editor.move_cursor((run_line + 1, 0))
        await pilot.press(*"    robot.log('edited by a person')", "enter")
        assert "robot.log('edited by a person')" in lab.code.code
        frames_before = lab.world.frames
        await pilot.press("ctrl+r")
        await stage(pilot, app, "verdict")
        log = log_text(app)
        assert "you edited the code and ran it" in log
        assert "edited by a person" in log.split("you edited the code and ran it")[1]  # the sandbox ran our line
        assert lab.world.frames > frames_before  # the view followed the run
        verdict = lab.verdict.verdict
        assert verdict["success"] is True and verdict["checks"] and all(c["passed"] for c in verdict["checks"])
        assert verdict["critic"] is None  # the checks decide, so by default the critic is not asked...
        assert app.lab.check_action("ask_critic", ()) is True
        await pilot.press("c")  # ...until the person asks for its opinion
        await wait_for(pilot, lambda: lab.stage == "verdict" and (lab.verdict.verdict or {}).get("critic"), 60,
                       what="the verdict with the critic's opinion")
        verdict = lab.verdict.verdict
        assert app.lab.check_action("ask_critic", ()) is False  # asked once
        shown = str(lab.verdict.render())
        assert "SUCCESS" in shown and "critic" in shown and "confidence 90%" in shown
        assert verdict["checks"][0]["name"] in shown
        await pilot.press("a")
        await stage(pilot, app, "store")
        modal = app.screen
        modal.query_one("#s-name").value = "place_red_cube_by_hand"
        modal.query_one("#s-description").value = "Move the red cube onto a free table spot, edited in the lab."
        await pilot.press("ctrl+s")
        await wait_for(pilot, lambda: not app.loop_running, 60, what="the run to finish")
        assert "stored skill place_red_cube_by_hand@1" in log_text(app)
        assert "run finished: 1 of 1 tasks succeeded" in lab.status.text
        record = app.library.get("place_red_cube_by_hand")
        assert "edited by a person" in app.library.read_source(record.name, record.version)

        await pilot.press("f2")
        skills = app.screen
        await wait_for(pilot, lambda: "place_red_cube_by_hand@1" in skills.query_one("SkillTable").refs, 30,
                       what="the stored skill in the table")
        await pilot.press(*"red cube onto a free spot edited in the lab")
        await wait_for(pilot, lambda: "closest" in str(skills.query_one("#skills-status").render()), 90,
                       what="the semantic search")
        table = skills.query_one("SkillTable")
        assert table.refs[0] == "place_red_cube_by_hand@1"
        assert "edited by a person" in skills.query_one("#skill-code").text
        tree = skills.query_one("CallTree")
        assert "place_red_cube_by_hand@1" in str(tree.root.label)
        assert any("pick_and_place_cube" in str(n.label) for n in tree.root.children)

        await pilot.press("enter")  # from the search box to the table: the skill keys work there
        assert app.focused is table and table.selected_ref == "place_red_cube_by_hand@1"
        await pilot.press("r")  # re-verify on a fresh seeded scene, in the sandbox
        await wait_for(pilot, lambda: any(n.title == "re-verify" for n in app._notifications), 90,
                       what="the re-verification")
        note = next(n for n in app._notifications if n.title == "re-verify")
        assert note.message == "place_red_cube_by_hand@1: passed", note.message
        archive = tmp_path / "skills.tar.gz"
        await pilot.press("x")
        app.screen.query_one("#answer").value = str(archive)
        await pilot.press("enter")
        await wait_for(pilot, lambda: archive.is_file(), 30, what="the exported archive")
        await wait_for(pilot, lambda: app.screen is skills, 5, what="the export dialog to close")
        await pilot.press("delete")
        await pilot.press("y")
        await wait_for(pilot, lambda: "place_red_cube_by_hand@1" not in table.refs, 30, what="the deletion")
        assert "place_red_cube_by_hand" not in app.library.names()

        await pilot.press("escape", "escape", "f3")
        runs = app.screen
        await wait_for(pilot, lambda: runs.query_one("#runs-table").row_count >= 1, 10, what="the run in Runs")
        await wait_for(pilot, lambda: runs.query_one("#attempts-table").row_count >= 1, 10, what="its attempt")


@async_test
async def test_stop_retry_override_and_cancel(tmp_path):
    app = real_app(tmp_path, sim__realtime=1.0, loop__retries=3)
    async with app.run_test(size=SIZE) as pilot:
        lab = app.lab
        await stage(pilot, app, "proposal")
        await pilot.press("a")
        await stage(pilot, app, "code")
        await pilot.press("a")
        await wait_for(pilot, lambda: lab.executing, 30, what="the attempt to start")
        start_frames, t0 = lab.world.frames, time.monotonic()
        await wait_for(pilot, lambda: time.monotonic() - t0 > 2.0, 10, what="two seconds of the run")
        assert lab.executing, "the attempt ended before it could be watched"
        # Live, not only at the end: several frames arrived while the skill was still running. (The rate
        # itself, 16-17 Hz here, is a figure for a benchmark, not a timed assertion.)
        frames = lab.world.frames - start_frames
        assert frames >= 3, f"the view updated only {frames} times in 2 s of execution"
        assert "x stops it" in lab.status.text
        await pilot.press("x")
        await stage(pilot, app, "verdict")
        attempt = app.history.tasks[lab.task_id].attempts[1]
        assert attempt.ended == "stopped"
        assert "world restored" in log_text(app)
        pre = lab.last_result["pre"]
        await wait_for(pilot, lambda: lab.objects.observation["objects"] == pre["objects"], 10,
                       what="the table to show the restored positions")
        assert lab.objects.observation["holding"] is None
        shown = str(lab.verdict.render())
        # not judged, the task's checks named as not run (not "critic-only", as for a task without checks)
        assert lab.verdict.verdict["success"] is False and "NOT JUDGED" in shown and "critic-only" not in shown
        assert shown.count("not run") == len(lab.task_card.proposal["checks"]) >= 1
        # not judged on the state at the stop (the world was put back): no checks, no critic call
        stopped_verdict = lab.verdict.verdict
        assert stopped_verdict["checks"] == [] and stopped_verdict["critic"] is None
        assert "not judged" in stopped_verdict["reason"]

        app.session.world.realtime = 0.0  # flat out from here on
        await pilot.press("r")  # retry with reflection
        await wait_for(pilot, lambda: lab.stage == "code" and lab.attempt == 2, 60, what="attempt 2's code")
        assert "reflection:" in log_text(app)
        assert lab.verdict.verdict is None  # attempt 1's verdict is not left beside attempt 2's code
        # the planner was told of a stop by the person, not of an error to fix
        assert "fix the line named in the error" not in log_text(app) and "stopped by the person" in log_text(app)
        await pilot.press("a")
        await stage(pilot, app, "verdict")
        assert lab.verdict.verdict["success"] is True
        await pilot.press("o")
        modal = app.screen
        assert modal.query_one("#o-failure").value
        modal.query_one("#o-note").value = "I want it placed more gently"
        await pilot.press("ctrl+s")
        await wait_for(pilot, lambda: lab.stage == "code" and lab.attempt == 3, 60, what="attempt 3 after override")
        assert "you overrode the verdict: failure (I want it placed more gently)" in log_text(app)
        await pilot.press("X")  # cancel the run: asked first
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), 10, what="the cancel question")
        await pilot.press("y")
        await wait_for(pilot, lambda: not app.loop_running, 30, what="the run to be cancelled")
        assert "run cancelled" in lab.status.text
        assert app.history.tasks[lab.task_id].attempts[2].success is True  # the verdict as judged, before override


@async_test
async def test_no_ollama_server_is_a_modal_with_the_fix(tmp_path):
    from fake_ollama import closed_port

    host = f"http://127.0.0.1:{closed_port()}"
    app = real_app(tmp_path, llm__backend="ollama", llm__ollama_host=host, llm__retries=0, llm__timeout_s=5.0)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ProblemModal) and app.screen.query("#act-scripted"), 60,
                       what="the problem modal")
        modal = app.screen
        message = str(modal.query_one("#problem-message").render())
        fix = str(modal.query_one("#problem-fix").render())
        assert "Ollama" in message and host.removeprefix("http://") in message and "Traceback" not in message
        assert "ollama serve" in fix
        assert app.lab.status.mode == "error"
        await click_when_shown(pilot, "#act-scripted")
        await stage(pilot, app, "proposal")
        assert app.settings.llm.backend == "scripted"


@async_test
async def test_a_missing_model_says_how_to_pull_it(tmp_path):
    from fake_ollama import FakeOllama

    with FakeOllama(models=["qwen2.5-coder:1.5b"]) as fake:
        app = real_app(tmp_path, llm__backend="ollama", llm__ollama_host=fake.url, llm__model="not-pulled:7b",
                       llm__retries=0)
        async with app.run_test(size=SIZE) as pilot:
            await wait_for(pilot, lambda: isinstance(app.screen, ProblemModal) and app.screen.query("#act-close"),
                           60, what="the problem modal")
            problem = app.screen.problem
            assert problem.title == "Model missing" and "not-pulled:7b" in problem.message
            assert "ollama pull not-pulled:7b" in problem.fix


@async_test
async def test_a_sandbox_limit_is_a_notification_with_the_fix(tmp_path):
    app = real_app(tmp_path, sandbox__step_budget=200_000)
    async with app.run_test(size=SIZE) as pilot:
        lab = app.lab
        await stage(pilot, app, "proposal")
        await pilot.press("a")
        await stage(pilot, app, "code")
        run_line = next(i for i, line in enumerate(lab.code.code.splitlines()) if line.startswith("def run("))
        await pilot.press("e")
        lab.code.editor.move_cursor((run_line + 1, 0))
        await pilot.press(*"    while True:", "enter", *"        pass", "enter")
        await pilot.press("ctrl+r")
        await stage(pilot, app, "verdict")
        assert lab.last_result["ended"] == "step_budget"
        notes = [n for n in app._notifications if n.title.startswith("Sandbox limit")]
        assert notes and "step_budget" in notes[0].message
        log = log_text(app)
        assert "step_budget" in log and "world restored" in log and "Traceback" not in log
        assert lab.verdict.verdict["success"] is False
        # an edit the loop's validation refuses is never run nor replaced: it comes back at the problem's line
        await pilot.press("r")
        await wait_for(pilot, lambda: lab.stage == "code" and lab.attempt == 2, 60, what="attempt 2's code")
        await pilot.press("e")
        lab.code.editor.move_cursor((0, 0))
        await pilot.press(*"import os", "enter")
        logged, seen, handle = len(lab.log_view.lines_text), [], lab.handle_event
        lab.handle_event = lambda event: (seen.append(event), handle(event))
        await pilot.press("ctrl+r")
        await wait_for(pilot, lambda: lab.refused_edit is not None and lab.stage == "code", 60,
                       what="the refused edit back in the editor")
        lab.handle_event = handle
        # the refusal is logged once: a warning per problem of its CodeReady and the lab's line saying where
        # the edit failed, while the loop's warning notice that says the same is not logged a second time
        problems = [e.problems for e in seen if e.kind == "code_ready"][-1]
        assert problems and any(e.kind == "notice" and e.level == "warning" for e in seen)
        warnings = [line for line in lab.log_view.lines_text[logged:] if line.startswith("⚠ ")]
        assert len(warnings) == len(problems) + 1
        assert lab.attempt == 2 and lab.code.code.startswith("import os\n")
        assert lab.code.editor.selection.start == (0, 0) and app.focused is lab.code.editor  # at line 1
        assert "line 1" in str(lab.code.query_one("#problems").render())
        assert lab.last_result["ended"] == "step_budget"  # attempt 2 did not run
        await pilot.press("ctrl+o")  # drop the edit: the planner's attempt 2 runs
        await pilot.press("ctrl+r")
        await stage(pilot, app, "verdict")
        assert lab.attempt == 2 and lab.last_result["ended"] != "step_budget"


@async_test
async def test_lab_resumes_a_headless_run(tmp_path):
    """`rvlab --resume RUN_DIR` in the lab: the curriculum memory carries over, so the next task is proposed."""
    from inprocess import run_rvlab, without_rvlab_settings
    from rvlab.tui.app import resumed_session_factory

    home = tmp_path / "home"
    # the headless run in this process (a child would import torch and load the embedding model again)
    code, _, err = run_rvlab(["--auto", "--llm", "scripted", "--tasks", "1", "--home", str(home)],
                             without_rvlab_settings())
    assert code == 0, err[-2000:]
    run_dir = next((home / "runs").iterdir())
    app = real_app(tmp_path)
    app.session_factory = resumed_session_factory(str(run_dir), app, {"loop.tasks": 2})
    async with app.run_test(size=SIZE) as pilot:
        await stage(pilot, app, "proposal")
        assert app.lab.task_card.proposal["name"] == "put_cube_in_box"  # task 1 (place_cube_at_spot) was done
        assert app.n_tasks == 1
        assert "resuming" in log_text(app)
