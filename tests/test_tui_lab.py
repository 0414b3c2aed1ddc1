"""Pilot tests of the lab's flows against a fake session (fast, no simulator): every decision a person can
make reaches the loop as the right approval decision, and the screens show what the loop is doing."""

from __future__ import annotations

import pytest

from rvlab.approval import CodeDecision, ProposalDecision, StoreDecision, VerdictDecision
from rvlab.config import Settings
from rvlab.tui.app import LabApp
from rvlab.tui.screens.dialogs import ConfirmModal, ProblemModal
from test_tui_support import OBS, async_test, click_when_shown, fake_factory, wait_for
from test_tui_support import async_test
from rvlab.skillcode import SKILL_NAME_RULE

SIZE = (160, 48)


def make_app(tmp_path, **kw):
    s = Settings()
    s.home = str(tmp_path / "home")
    s.llm.backend = "scripted"
    s.llm.ollama_host = "http://127.0.0.1:9"  # the Settings screen asks the host for models: never a real one
    factory = kw.pop("factory", None) or fake_factory(**{k: kw.pop(k) for k in ("exec_s", "n_tasks") if k in kw})
    app = LabApp(s, session_factory=factory, renderer=False, **kw)
    return app, factory


async def to_stage(pilot, app, stage, timeout=10.0):
    await wait_for(pilot, lambda: app.lab.stage == stage, timeout, what=f"the lab waiting for {stage}")


async def approve_to_verdict(pilot, app):
    """Approve the proposal and the code, and wait for the first verdict."""
    await to_stage(pilot, app, "proposal")
    await pilot.press("a")
    await to_stage(pilot, app, "code")
    await pilot.press("a")
    await to_stage(pilot, app, "verdict")


def decisions(factory):
    return factory.made[-1].loop.decisions


@async_test
async def test_first_screen_appears_before_any_session(tmp_path):
    app, factory = make_app(tmp_path, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.session is None and factory.made == []
        assert "ctrl+n" in app.lab.status.text
        await pilot.press("ctrl+n")
        await to_stage(pilot, app, "proposal")
        assert len(factory.made) == 1


@async_test
async def test_approve_edit_run_and_store(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        lab = app.lab
        assert "waiting for you: review the proposed task" in lab.status.text
        assert "move_red_cube" in str(lab.task_card.render())
        await pilot.press("a")
        await to_stage(pilot, app, "code")
        assert 'robot.log("moving")' in lab.code.code and lab.code.editable
        # streamed tokens went into the editor before CodeReady replaced them
        await pilot.press("e")
        assert app.focused is lab.code.editor
        editor = lab.code.editor
        editor.move_cursor((4, 0))
        await pilot.press(*"    robot.log('edited')", "enter")
        assert app.lab.stage == "code"  # typing letters did not trigger the lab's keys
        await pilot.press("ctrl+r")
        await wait_for(pilot, lambda: lab.stage == "verdict", what="the verdict")
        ran = factory.made[-1].loop.ran_code[-1]
        assert "robot.log('edited')" in ran
        assert decisions(factory)[1] == CodeDecision("approve", code=ran)
        assert not lab.code.editable and app.focused is not editor
        assert "SUCCESS" in str(lab.verdict.render()) and "near_xy" in str(lab.verdict.render())
        assert lab.objects.observation["objects"]["cube_red"]["position"][1] > -0.2  # live positions moved
        await pilot.press("a")
        await to_stage(pilot, app, "store")
        modal = app.screen
        name = modal.query_one("#s-name")
        name.value = "move_red_cube_edited"
        await pilot.press("ctrl+s")
        await wait_for(pilot, lambda: not app.loop_running, what="the run to end")
        store = decisions(factory)[-1]
        assert store == StoreDecision("store", name="move_red_cube_edited", description=store.description, tags=[])
        assert "stored skill move_red_cube_edited@1" in "\n".join(lab.log_view.lines_text)
        assert "run finished" in lab.status.text


@async_test
async def test_regenerate_skip_and_edited_proposal(tmp_path):
    app, factory = make_app(tmp_path, n_tasks=2)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        await pilot.press("g")
        await wait_for(pilot, lambda: "_again" in (app.lab.task_card.proposal or {}).get("name", ""), what="regen")
        await to_stage(pilot, app, "proposal")
        await pilot.press("s")  # skip task 1
        await wait_for(pilot, lambda: app.lab.task_id == 1 and app.lab.stage == "proposal", what="task 2")
        await pilot.press("e")
        modal = app.screen
        modal.query_one("#p-name").value = "my_edited_task"
        modal.query_one("#p-difficulty").value = "3"
        await pilot.press("ctrl+s")
        await to_stage(pilot, app, "code")
        d = decisions(factory)
        assert [x.action for x in d[:3]] == ["regenerate", "skip", "approve"]
        assert d[2].proposal["name"] == "my_edited_task" and d[2].proposal["difficulty"] == 3
        assert d[2].proposal["checks"] == [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01}]
        await pilot.press("s")  # skip at the code stage too
        await wait_for(pilot, lambda: not app.loop_running, what="the run to end")
        assert decisions(factory)[-1] == CodeDecision("skip")


@async_test
async def test_type_your_own_task(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        app.current_observation = OBS
        await pilot.press("t")
        await pilot.press(*"move cube_green to 0.5, 0.1", "enter")
        await wait_for(pilot, lambda: getattr(app.screen, "derived", None), what="the derived checks shown")
        await pilot.press("enter")  # the checks are shown first; Enter again uses the task
        await to_stage(pilot, app, "code")
        d = decisions(factory)[0]
        assert d.action == "approve" and d.proposal["source"] == "user"
        assert d.proposal["checks"] and d.proposal["checks"][0]["obj"] == "cube_green"
        await pilot.press("f3")  # the Runs screen names the task that runs, not the curriculum's proposal
        table = app.screen.query_one("#attempts-table")
        await wait_for(pilot, lambda: table.row_count >= 1, what="the live run's rows")
        assert table.get_row_at(0)[1] == d.proposal["name"] != "move_red_cube"


@async_test
async def test_stop_a_running_attempt_restores_the_world(tmp_path):
    app, factory = make_app(tmp_path, exec_s=20.0)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        await pilot.press("a")
        await to_stage(pilot, app, "code")
        assert not app.lab.check_action("stop", ())
        await pilot.press("a")
        await wait_for(pilot, lambda: app.lab.executing and app.lab.objects.observation, what="the run to start")
        await wait_for(pilot, lambda: app.lab.objects.observation["objects"]["cube_red"]["position"][1] > -0.15,
                       what="the cube to move")
        assert "x stops it" in app.lab.status.text
        await pilot.click("#stop")
        await to_stage(pilot, app, "verdict")
        log = lambda: "\n".join(app.lab.log_view.lines_text)  # noqa: E731 (the log catches up on a busy machine)
        await wait_for(pilot, lambda: "stopped" in log() and "world restored" in log(), what="the stop in the log")
        await wait_for(pilot, lambda: app.lab.objects.observation["objects"]["cube_red"]["position"][1] == -0.2,
                       what="the restored position")
        shown = str(app.lab.verdict.render())
        # not judged, and the task's check named as not run: not mistaken for a task without checks
        assert "NOT JUDGED" in shown and "near_xy(cube_red, [0.5, 0.1]" in shown and "not run" in shown
        assert "critic-only" not in shown and "agreement" not in shown
        await pilot.press("r")  # retry: attempt 1's verdict does not stay beside attempt 2's code
        await wait_for(pilot, lambda: app.lab.stage == "code" and app.lab.attempt == 2, what="attempt 2")
        assert app.lab.verdict.verdict is None and "no verdict yet" in str(app.lab.verdict.render())


@async_test
async def test_override_and_retry_verdicts(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await approve_to_verdict(pilot, app)
        await pilot.press("r")  # retry with reflection
        await wait_for(pilot, lambda: app.lab.stage == "code" and app.lab.attempt == 2, what="attempt 2")
        assert "wrong target" in "\n".join(app.lab.log_view.lines_text)
        assert app.lab.code.has_previous
        await pilot.press("d")
        assert app.lab.code.diffing and "moving again 2" in str(app.lab.code.query_one("#diff-text").render())
        await pilot.press("d", "a")
        await to_stage(pilot, app, "verdict")
        await pilot.press("o")
        modal = app.screen
        assert modal.query_one("#o-failure").value  # the opposite of the verdict is preselected
        modal.query_one("#o-note").value = "the cube is tilted"
        await pilot.press("ctrl+s")
        await wait_for(pilot, lambda: not app.loop_running, what="the run to end")
        d = decisions(factory)
        assert d[2] == VerdictDecision("retry")
        assert d[-1] == VerdictDecision("override", success=False, note="the cube is tilted")
        assert "overridden: failure" in str(app.lab.verdict.render())


@async_test
async def test_palette_lists_only_the_actions_valid_now(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        names = [desc for _, desc, _ in app.lab.valid_actions()]
        assert "approve" in names and "regenerate" in names and "accept" not in names and "stop" not in names
        footer_keys = {b.binding.description for b in app.screen.active_bindings.values() if b.enabled}
        assert "approve" in footer_keys and "accept" not in footer_keys
        from textual.command import CommandList, CommandPalette

        await pilot.press("ctrl+p")
        await wait_for(pilot, lambda: isinstance(app.screen, CommandPalette), what="the command palette")
        await pilot.press(*"approve")
        options = app.screen.query_one(CommandList)

        def prompts() -> list[str]:
            return [str(options.get_option_at_index(i).prompt) for i in range(options.option_count)]

        await wait_for(pilot, lambda: any("Lab: approve" in p for p in prompts()), what="Lab: approve listed")
        prompts = prompts()
        assert not any("accept" in p for p in prompts)
        await pilot.press("enter")
        await to_stage(pilot, app, "code")
        assert decisions(factory)[0] == ProposalDecision("approve")


@async_test
async def test_screens_and_escape(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        await pilot.press("f2")
        assert app.current_mode == "skills"
        await wait_for(pilot, lambda: app.screen.query_one("SkillTable").row_count == 1, what="skills listed")
        assert app.focused.id == "skills-search"  # type to search at once
        await pilot.press(*"pick")
        await wait_for(pilot, lambda: "closest to “pick”" in str(app.screen.query_one("#skills-status").render()),
                       what="a search result")
        assert app.screen.query_one("SkillTable").refs == ["pick_and_place_cube@1"]
        assert "def run" in app.screen.query_one("#skill-code").text
        await pilot.press("escape")  # clears the search first
        assert app.screen.query_one("#skills-search").value == ""
        await pilot.press("escape")
        assert app.current_mode == "lab"
        await pilot.press("f3")
        assert app.current_mode == "runs"
        await wait_for(pilot, lambda: app.screen.query_one("#runs-table").row_count >= 1, what="the live run")
        await pilot.press("escape")
        await pilot.press("f4")
        assert app.current_mode == "settings"
        await pilot.press("escape")
        assert app.current_mode == "lab"
        await pilot.press("a")
        await to_stage(pilot, app, "code")
        await pilot.press("e")
        assert app.focused is app.lab.code.editor
        await pilot.press("escape")
        assert app.focused is None and app.lab.stage == "code"


@async_test
async def test_waiting_elsewhere_is_announced(tmp_path):
    app, factory = make_app(tmp_path, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("f2")
        app.start_run()
        await wait_for(pilot, lambda: app.lab.stage == "proposal", what="proposal")
        await wait_for(pilot, lambda: any("waiting for you" in n.message for n in app._notifications),
                       what="the notification")


@async_test
async def test_runs_screen_opens_an_attempt(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await approve_to_verdict(pilot, app)
        await pilot.press("j")  # reject
        await wait_for(pilot, lambda: app.lab.stage == "code", what="attempt 2")
        await pilot.press("f3")
        runs = app.screen
        await wait_for(pilot, lambda: runs.query_one("#attempts-table").row_count >= 1, what="attempt rows")
        table = runs.query_one("#attempts-table")
        table.focus()
        await pilot.press("o")
        modal = app.screen
        assert modal.__class__.__name__ == "AttemptModal"
        assert 'robot.log("moving")' in modal.query_one("#attempt-code").text
        assert "moving step 1" in str(modal.query_one("#attempt-logs").render())
        await pilot.press("escape")
        assert app.screen is runs
        # sort by a header click (again: the other way) and filter by words
        try_x = sum(c.get_render_width(table) for c in table.ordered_columns[:2]) + 1  # the "try" header
        await pilot.click("#attempts-table", offset=(try_x, 0))
        assert runs.attempt_keys[:2] == [(0, 1), (0, 2)]
        await pilot.click("#attempts-table", offset=(try_x, 0))
        assert runs.attempt_keys[:2] == [(0, 2), (0, 1)]
        assert "sorted by try ↓" in str(runs.query_one("#runs-status").render())
        await pilot.press("f", *"returned")
        assert runs.attempt_keys == [(0, 1)] and table.row_count == 1
        await pilot.press("escape")
        assert table.row_count >= 2 and app.screen is runs


@async_test
async def test_settings_apply_and_validation(tmp_path):
    app, factory = make_app(tmp_path, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("f4")
        screen = app.screen
        screen.query_one("#set-llm__model").value = "qwen2.5-coder:7b"
        screen.query_one("#set-llm__roles__critic__temperature").value = "9"
        await pilot.press("ctrl+s")
        assert "temperature" in str(screen.query_one("#settings-problems").render())
        assert app.settings.llm.model != "qwen2.5-coder:7b"
        screen.query_one("#set-llm__roles__critic__temperature").value = "0.3"
        await pilot.press("ctrl+s")
        assert app.settings.llm.model == "qwen2.5-coder:7b" and app.settings.llm.roles["critic"].temperature == 0.3
        assert app.settings_dirty
        await wait_for(pilot, lambda: "Ollama" in str(screen.query_one("#settings-models").render())
                       or "models" in str(screen.query_one("#settings-models").render()), what="the model probe")


@async_test
async def test_settings_list_the_servers_models(tmp_path):
    from fake_ollama import FakeOllama

    app, factory = make_app(tmp_path, autostart=False)
    with FakeOllama(models=["qwen2.5-coder:1.5b", "llama3.2:3b"]) as fake:
        async with app.run_test(size=SIZE) as pilot:
            await pilot.press("f4")
            screen = app.screen
            screen.query_one("#set-llm__ollama_host").value = fake.url
            await pilot.press("ctrl+l")
            models = screen.query_one("#settings-models")
            await wait_for(pilot, lambda: "llama3.2:3b" in str(models.render()), what="the server's models")
            planner = screen.query_one("#set-llm__roles__planner__model")
            assert planner.suggester is not None
            assert await planner.suggester.get_suggestion("lla") == "llama3.2:3b"
            planner.value = "llama3.2:3b"
            await pilot.press("ctrl+s")
            assert app.settings.llm.model_for("planner") == "llama3.2:3b"


@async_test
async def test_a_locked_library_is_a_modal_with_the_fix(tmp_path):
    from rvlab.library.errors import LibraryLocked

    def factory(settings, emit, policy):
        raise LibraryLocked("the skill library index at /x is in use by another process")

    app, _ = make_app(tmp_path, factory=factory)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ProblemModal) and app.screen.query("#act-close"),
                       what="the problem modal")
        assert app.screen.problem.title == "Skill library locked"
        assert "--library" in str(app.screen.query_one("#problem-fix").render())
        assert not app.screen.query("#act-scripted")  # not an LLM problem
        await pilot.press("escape")
        assert not isinstance(app.screen, ProblemModal) and not app.loop_running


@async_test
async def test_a_failed_start_is_a_modal_with_the_fix(tmp_path):
    from rvlab.agents.llm.base import LLMError

    good = fake_factory()
    calls = []

    def factory(settings, emit, policy):
        calls.append(settings.llm.backend)
        if settings.llm.backend != "scripted":
            raise LLMError("cannot reach Ollama at http://127.0.0.1:9", "start the server: `ollama serve`")
        return good(settings, emit, policy)

    app, _ = make_app(tmp_path, factory=factory)
    app.settings.llm.backend = "ollama"
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ProblemModal) and app.screen.query("#act-scripted"),
                       what="the problem modal")
        modal = app.screen
        assert "ollama serve" in str(modal.query_one("#problem-fix").render())
        assert "Traceback" not in str(modal.query_one("#problem-message").render())
        assert "error" in app.lab.status.mode
        await click_when_shown(pilot, "#act-scripted")
        await to_stage(pilot, app, "proposal")
        assert calls == ["ollama", "scripted"]


@async_test
async def test_quit_cancels_a_waiting_loop(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        await pilot.press("ctrl+q")  # a run is going: the lab asks first, as for ctrl+n
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the quit question")
        await pilot.press("escape")  # no: the run goes on
        await wait_for(pilot, lambda: not isinstance(app.screen, ConfirmModal), what="the question to close")
        assert app.is_running and app.loop_running and app.lab.stage == "proposal"
        await pilot.press("ctrl+q")
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the quit question")
        await app.run_action("quit")  # ctrl+q again quits (pilot.press would wait for a screen going away)
        await wait_for(pilot, lambda: not app.is_running, what="the app to exit")
    assert app.wait_closed(10) and factory.made[-1].closed
    assert decisions(factory)[-1] == ProposalDecision("stop")
    assert app.return_code == 0


@async_test
async def test_the_status_line_counts_the_embedding_model_load_and_learns_its_length(tmp_path):
    import re

    from rvlab.tui.timings import EMBEDDING_LOAD, read_timing

    note = re.compile(r"loading embedding model… (\d+) s")
    for run in (1, 2):
        app, factory = make_app(tmp_path, factory=fake_factory(embed_load_s=2.2))
        async with app.run_test(size=SIZE) as pilot:
            context = lambda: app.lab.status.context  # noqa: E731
            await wait_for(pilot, lambda: (m := note.search(context())) and int(m.group(1)) >= 1,
                           what="the seconds counted")
            if run == 2:  # the first load's time (2.2 s and what a loaded machine adds) is the estimate
                assert re.search(r"of about \d+ s", context()), context()
            await wait_for(pilot, lambda: "loading" not in context(), what="the note to go once loaded")
        assert 2.0 <= read_timing(app.settings.home_dir, EMBEDDING_LOAD) < 10


def test_quitting_does_not_wait_for_the_model_load_or_the_session_close(tmp_path):
    """A confirmed quit ends the lab at once: its event loop is gone while a thread job is still loading the
    embedding model (which once held the process for the whole load, 15 s) and while the session is still
    closing; the close finishes after it (`wait_closed`). Asserted by order, not by a time: the load takes
    20 s and the close 3 s, so a lab that waited for either would be seen to."""
    import asyncio

    app, factory = make_app(tmp_path, factory=fake_factory(close_s=3.0, embed_load_s=20.0))

    async def scenario():
        async with app.run_test(size=SIZE) as pilot:
            await to_stage(pilot, app, "proposal")
            await wait_for(pilot, lambda: "loading embedding model" in app.lab.status.context, what="the model load")
            await pilot.press("ctrl+q")
            await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the quit question")
            await app.run_action("quit")
            await wait_for(pilot, lambda: not app.is_running, what="the app to exit")

    asyncio.run(scenario())
    session = factory.made[-1]
    assert not session.library.embedder.loaded  # gone before the model had loaded
    assert not session.closed  # and before the session had closed
    assert app.wait_closed(10) and session.closed
    assert decisions(factory)[-1] == ProposalDecision("stop")


@pytest.mark.parametrize("size", [(80, 24), (200, 60)])
@async_test
async def test_layout_survives_small_and_large_terminals(tmp_path, size):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=size) as pilot:
        await to_stage(pilot, app, "proposal")
        assert app.lab.world.size.width > 0 and app.lab.code.size.height > 0


@async_test
async def test_at_80x24_the_footer_keeps_help_and_quit_and_the_task_card_its_checks(tmp_path):
    from textual.widgets._footer import FooterKey

    from rvlab.tui.widgets.footer import key_width

    app, factory = make_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        lab = app.lab

        def footer_keys():
            return [k for k in lab.query(FooterKey) if k.region.area]

        await to_stage(pilot, app, "proposal")
        await wait_for(pilot, lambda: any(k.description == "approve" for k in footer_keys()), what="the footer")
        shown = [k.description for k in footer_keys()]
        assert {"help", "quit", "approve", "edit", "type your task"} <= set(shown), shown
        assert sum(key_width(k) for k in footer_keys()) <= 80
        assert all(k.region.right <= 80 for k in footer_keys())
        # the card being approved shows all of it, its check included (no scrolling needed)
        card = lab.task_card

        def needed_lines() -> int:  # the card's text wrapped to the card's width
            from rich.console import Console

            return len(card.render_proposal(card.proposal).wrap(Console(width=200), card.size.width))

        assert "near_xy(cube_red" in str(card.render())
        await wait_for(pilot, lambda: card.size.width and card.size.height >= needed_lines() >= 6,
                       what="the whole task card in view")
        assert lab.status.size.height <= 3
        await pilot.press("a")
        await to_stage(pilot, app, "code")
        await wait_for(pilot, lambda: any(k.description == "approve & run" for k in footer_keys()),
                       what="the code stage's footer")
        assert {"help", "quit"} <= {k.description for k in footer_keys()}
        assert lab.code.size.height >= 3


@async_test
async def test_the_footer_is_composed_again_only_when_its_keys_change(tmp_path):
    """The lab refreshes its bindings on every loop event; the footer's keys are mounted anew only when what
    they show changed (a recompose per log line was a fifth of the lab's CPU time)."""
    from textual.widgets._footer import FooterKey

    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        lab = app.lab
        await to_stage(pilot, app, "proposal")
        await wait_for(pilot, lambda: any(k.description == "approve" for k in lab.query(FooterKey)), what="the footer")
        before = [id(k) for k in lab.query(FooterKey)]
        for _ in range(5):
            lab.refresh_bindings()
            await pilot.pause()
        assert [id(k) for k in lab.query(FooterKey)] == before  # the same key widgets: nothing recomposed
        await pilot.press("a")
        await to_stage(pilot, app, "code")
        await wait_for(pilot, lambda: any(k.description == "approve & run" for k in lab.query(FooterKey)),
                       what="the code stage's footer")
        assert not {id(k) for k in lab.query(FooterKey)} & set(before)  # other keys valid: composed anew


@async_test
async def test_keys_can_be_remapped(tmp_path, monkeypatch):
    keymap = tmp_path / "keymap.toml"
    keymap.write_text('"lab.approve_proposal" = "y"\n')
    monkeypatch.setattr("rvlab.tui.app._keymap_file", lambda: keymap)
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        await pilot.press("y")
        await to_stage(pilot, app, "code")
        assert decisions(factory)[0] == ProposalDecision("approve")


def test_the_lab_needs_a_terminal(capsys, monkeypatch):
    import argparse

    from rvlab.tui.launch import cmd_lab

    monkeypatch.delenv("TEXTUAL_DRIVER", raising=False)
    monkeypatch.setattr("sys.stdin.isatty", lambda: False, raising=False)
    assert cmd_lab(argparse.Namespace(), Settings()) == 2
    assert "--auto" in capsys.readouterr().err


@async_test
async def test_the_store_dialog_waits_for_the_lab(tmp_path):
    from rvlab.tui.screens.store import StoreModal

    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await approve_to_verdict(pilot, app)
        await pilot.press("f2")
        app.lab.action_accept()
        await to_stage(pilot, app, "store")
        # the notice is sent as the store question arrives, where a dialog would have been opened
        await wait_for(pilot, lambda: any("store the skill" in n.message for n in app._notifications),
                       what="the notification")
        assert app.current_mode == "skills" and not isinstance(app.screen, StoreModal)
        await pilot.press("escape")
        await wait_for(pilot, lambda: isinstance(app.screen, StoreModal), what="the store dialog in the lab")
        await pilot.press("ctrl+s")
        await wait_for(pilot, lambda: not app.loop_running, what="the run to end")
        assert decisions(factory)[-1].action == "store"


@async_test
async def test_cancel_run_asks_first(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await to_stage(pilot, app, "proposal")
        await pilot.press("X")  # next to x (stop the attempt): the whole run, so the lab asks
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the cancel question")
        assert "Cancel the whole run?" in app.screen.question
        await pilot.press("n")
        await wait_for(pilot, lambda: not isinstance(app.screen, ConfirmModal), what="the question to close")
        assert app.loop_running and app.lab.stage == "proposal" and decisions(factory) == []
        await pilot.press("X")
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmModal), what="the cancel question")
        await pilot.press("y")
        await wait_for(pilot, lambda: not app.loop_running, what="the run to end")
        assert decisions(factory) == [ProposalDecision("stop")]
        assert "run cancelled" in app.lab.status.text


# ---- the store dialog labels the name with the one skill-name rule ----

@async_test
async def test_the_store_dialog_labels_the_name_with_the_rule() -> None:
    from textual.app import App
    from textual.widgets import Label

    from rvlab.tui.screens.store import StoreModal

    app = App()
    async with app.run_test(size=(120, 40)) as pilot:
        modal = StoreModal("stack_two_cubes", "Stack cubes.", ["stack"])
        app.push_screen(modal)
        await pilot.pause()
        labels = [str(label.render()) for label in modal.query(Label)]
        assert f"name ({SKILL_NAME_RULE})" in labels
        assert not any("lower_case_with_underscores" in text for text in labels)
