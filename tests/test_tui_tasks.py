"""Pilot tests of tasks from people in the lab: typed text becomes checks (phrase rules, else the session's
LLM: the real Ollama client against the fake server on loopback), the checks are shown and editable before
anything runs, invalid edits are explained and kept, critic-only tasks say so, and the loop's decomposition
of a task shows as sub-goals."""

from __future__ import annotations

import json
import threading
from typing import Any

from fake_ollama import DEFAULT_MODEL, FakeOllama, Reply

from rvlab.config import Settings
from rvlab.tui.app import LabApp
from rvlab.tui.checks_text import CRITIC_ONLY, readable_check
from rvlab.tui.screens.proposal_edit import TaskTextModal
from test_tui_support import OBS, async_test, fake_factory, wait_for

SIZE = (160, 48)

TOWER = {"name": "tower_of_both_cubes", "description": "Stack cube_red on cube_green to make a tower.",
         "success_criteria": "cube_red rests on cube_green",
         "checks": [{"check": "stack", "objs": ["cube_green", "cube_red"]},
                    {"check": "unchanged", "except": ["cube_red"]}],
         "difficulty": 3, "required_skills": []}

DECOMPOSITION = {"subgoals": [  # the shape rvlab.agents.decompose writes
    {"index": 1, "obj": "cube_blue", "action": "in_box", "target": [0.47, 0.24, 0.031], "support": None,
     "text": "cube_blue: into the box at its own spot, centre [0.47, 0.24, 0.031]", "covered_by": "put_cube_in_box",
     "call": 'skills.call("put_cube_in_box", cube="cube_blue")'},
    {"index": 2, "obj": "cube_red", "action": "stack_on", "target": [0.55, -0.1, 0.075], "support": "cube_green",
     "text": "cube_red: onto cube_green, centre [0.55, -0.1, 0.075]", "covered_by": None, "call": None}],
    "notes": ["cube_red needs cube_green in place first"]}


class GatedLLM:
    """The session's real backend, held at a gate so a test can see the lab while the model is being asked
    (and that the lab still answers then: the call runs in a worker, not on the UI thread)."""

    def __init__(self, backend: Any) -> None:
        self.backend = backend
        self.gate = threading.Event()
        self.waiting = threading.Event()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.backend, name)

    def complete(self, *args: Any, **kwargs: Any) -> Any:
        self.waiting.set()
        self.gate.wait(10)
        return self.backend.complete(*args, **kwargs)


def make_app(tmp_path, llm: Any = None, ollama_url: str = "", **kw: Any) -> tuple[LabApp, Any]:
    s = Settings()
    s.home = str(tmp_path / "home")
    s.llm.backend = "ollama" if ollama_url else "scripted"
    if ollama_url:
        s.llm.ollama_host = ollama_url
        s.llm.model = DEFAULT_MODEL
        s.llm.retries = 0
    factory = fake_factory(llm=llm, **kw)
    app = LabApp(s, session_factory=factory, renderer=False)
    return app, factory


def ollama_backend(url: str) -> Any:
    from rvlab.agents.llm.ollama_backend import OllamaBackend

    s = Settings()
    s.llm.ollama_host, s.llm.model, s.llm.timeout_s = url, DEFAULT_MODEL, 20.0
    return OllamaBackend(s.llm)


async def open_task_dialog(pilot, app) -> TaskTextModal:
    await wait_for(pilot, lambda: app.lab.stage == "proposal", what="the proposal")
    app.current_observation = OBS
    await pilot.press("t")
    await wait_for(pilot, lambda: isinstance(app.screen, TaskTextModal), what="the task dialog")
    return app.screen  # type: ignore[return-value]


async def type_task(pilot, modal: TaskTextModal, text: str) -> None:
    await pilot.press(*text, "enter")
    await wait_for(pilot, lambda: modal.derived is not None, what="the derived checks")


def shown(modal: TaskTextModal, selector: str) -> str:
    return str(modal.query_one(selector).render())


def decisions(factory):
    return factory.made[-1].loop.decisions


@async_test
async def test_a_phrase_rule_task_shows_its_checks_before_it_runs(tmp_path):
    with FakeOllama() as fake:
        app, factory = make_app(tmp_path, llm=ollama_backend(fake.url), ollama_url=fake.url)
        async with app.run_test(size=SIZE) as pilot:
            modal = await open_task_dialog(pilot, app)
            await type_task(pilot, modal, "stack the red cube on the green one")
            readable = shown(modal, ".checks-readable")
            lines = [ln.strip() for ln in readable.splitlines()]
            assert "• on_top(cube_red, cube_green)" in lines
            assert "• unchanged(except=[cube_red])" in lines
            assert "phrase rules" in shown(modal, "#task-summary")
            assert fake.chat_requests() == []  # the phrase rules covered it: the model was not asked
            assert decisions(factory) == []  # nothing runs before the person uses the task
            assert app.lab.stage == "proposal"
            await pilot.press("enter")  # Enter again uses it
            await wait_for(pilot, lambda: app.lab.stage == "code", what="the code stage")
            d = decisions(factory)[0]
            assert d.action == "approve" and d.proposal["source"] == "user"
            assert d.proposal["checks_origin"] == "phrase_rules"
            assert [c["check"] for c in d.proposal["checks"]] == ["on_top", "unchanged"]
            card = str(app.lab.task_card.render())
            assert "on_top(cube_red, cube_green)" in card and "phrase rules" in card


@async_test
async def test_free_text_asks_the_model_for_checks_in_a_worker(tmp_path):
    with FakeOllama() as fake:
        fake.queue(Reply(json.dumps(TOWER)))
        llm = GatedLLM(ollama_backend(fake.url))
        app, factory = make_app(tmp_path, llm=llm, ollama_url=fake.url)
        async with app.run_test(size=SIZE) as pilot:
            modal = await open_task_dialog(pilot, app)
            await pilot.press(*"build a tower, red cube on top", "enter")
            await wait_for(pilot, lambda: llm.waiting.is_set(), what="the model to be asked")
            assert f"asking the model ({DEFAULT_MODEL}) for checks" in shown(modal, "#task-help")
            await pilot.press("ctrl+s")  # the UI still answers while the model thinks; nothing is used yet
            assert "still deriving" in shown(modal, "#task-help") and app.screen is modal
            llm.gate.set()
            await wait_for(pilot, lambda: modal.derived is not None, what="the model's checks")
            requests = fake.chat_requests()
            assert len(requests) == 1
            prompt = "\n".join(m["content"] for m in requests[0].body["messages"])
            assert "build a tower, red cube on top" in prompt and "Request from a person" in prompt
            readable = shown(modal, ".checks-readable")
            # the guard is rvlab's, from what the goal moves (rvlab.agents.words), not the reply's except: the
            # tower moves both objects of this scene, so nothing is left to keep
            assert "stack([cube_green, cube_red])" in readable and "unchanged" not in readable
            assert "checks from the model" in shown(modal, "#task-summary")
            await pilot.press("ctrl+s")
            await wait_for(pilot, lambda: app.lab.stage == "code", what="the code stage")
            d = decisions(factory)[0]
            assert d.proposal["checks_origin"] == "llm"  # the reply's checks; the name is the request's own
            assert d.proposal["name"] == "user_build_tower_red_cube_on"
            assert d.proposal["checks"][0] == {"check": "stack", "objs": ["cube_green", "cube_red"], "tol": 0.01}


@async_test
async def test_an_invalid_checks_edit_shows_the_problem_and_keeps_the_text(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        modal = await open_task_dialog(pilot, app)
        await type_task(pilot, modal, "put cube_red on cube_green")
        editor = modal.checks_editor.editor
        editor.focus()
        editor.clear()
        bad_name = '{"check": "on_top", "a": "cube_purple", "b": "cube_green"}'
        await pilot.press(*bad_name)
        await pilot.pause()
        assert "cube_purple" in shown(modal, ".checks-problems")
        await pilot.press("ctrl+s")
        assert app.screen is modal and editor.text == bad_name  # refused, and kept as typed
        assert "do not validate" in shown(modal, "#task-help")
        modal.query_one("#task-text").focus()
        await pilot.press(*" please", "enter")  # new text would derive new checks: asked first, not replaced
        assert "replaces them" in shown(modal, "#task-help") and editor.text == bad_name
        editor.focus()
        editor.clear()
        broken = '{"check": "on_top", "a": '
        await pilot.press(*broken)
        await pilot.press("ctrl+s")
        assert app.screen is modal and editor.text == broken
        assert "not JSON" in shown(modal, ".checks-problems")
        assert decisions(factory) == []
        editor.clear()
        fixed = '{"check": "on_top", "a": "cube_green", "b": "cube_red"}'
        await pilot.press(*fixed)
        assert "on_top(cube_green, cube_red)" in shown(modal, ".checks-readable")
        await pilot.press("ctrl+s")
        await wait_for(pilot, lambda: app.lab.stage == "code", what="the code stage")
        d = decisions(factory)[0]
        assert d.proposal["checks"] == [{"check": "on_top", "a": "cube_green", "b": "cube_red", "tol": 0.01}]
        assert d.proposal["checks_origin"] == "given"  # the person's own checks now


@async_test
async def test_editing_a_proposal_refuses_checks_that_do_not_validate(tmp_path):
    app, factory = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: app.lab.stage == "proposal", what="the proposal")
        app.current_observation = OBS
        await pilot.press("e")
        modal = app.screen
        assert "near_xy(cube_red, [0.5, 0.1])" in str(modal.query_one(".checks-readable").render())
        editor = modal.query_one("#p-checks")
        editor.focus()
        editor.clear()
        typed = '{"check": "in_box", "obj": "cube_red"}'  # this scene has no box
        await pilot.press(*typed)
        await pilot.press("ctrl+s")
        assert app.screen is modal and editor.text == typed
        assert "no box" in str(modal.query_one(".checks-problems").render())
        editor.clear()
        await pilot.press(*'{"check": "lifted", "obj": "cube_red", "dz": 0.1}')
        await pilot.press("ctrl+s")
        await wait_for(pilot, lambda: app.lab.stage == "code", what="the code stage")
        d = decisions(factory)[0]
        assert d.proposal["checks"] == [{"check": "lifted", "obj": "cube_red", "dz": 0.1}]
        assert d.proposal["checks_origin"] == "given"


@async_test
async def test_a_task_without_checks_is_labelled_critic_only(tmp_path):
    app, factory = make_app(tmp_path)  # no LLM in the session: free text cannot get checks
    async with app.run_test(size=SIZE) as pilot:
        modal = await open_task_dialog(pilot, app)
        await type_task(pilot, modal, "wave at the camera")
        assert CRITIC_ONLY in shown(modal, "#task-summary")
        assert CRITIC_ONLY in shown(modal, ".checks-readable")
        await pilot.press("enter")
        await wait_for(pilot, lambda: app.lab.stage == "code", what="the code stage")
        d = decisions(factory)[0]
        assert d.proposal["checks"] == [] and d.proposal["checks_origin"] == "none"
        assert CRITIC_ONLY in str(app.lab.task_card.render())
        assert "critic-only" in "\n".join(app.lab.log_view.lines_text)
        await pilot.press("a")
        await wait_for(pilot, lambda: app.lab.stage == "verdict", what="the verdict")
        assert CRITIC_ONLY in str(app.lab.verdict.render())


@async_test
async def test_the_decomposition_shows_as_sub_goals_until_the_next_task(tmp_path):
    app, factory = make_app(tmp_path, decomposition=DECOMPOSITION, n_tasks=2)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: app.lab.stage == "proposal", what="the proposal")
        assert "sub-goals" not in str(app.lab.task_card.render())
        await pilot.press("a")
        await wait_for(pilot, lambda: app.lab.stage == "code", what="the code stage")
        card = str(app.lab.task_card.render())
        assert "1. cube_blue -> box spot [0.47, 0.24, 0.031] (covered by put_cube_in_box)" in card
        assert "2. cube_red -> on cube_green" in card and "(covered by" not in card.split("2. ")[1].split("\n")[0]
        assert "cube_red needs cube_green in place first" in card
        assert "decomposed into 2 sub-goal(s)" in "\n".join(app.lab.log_view.lines_text)
        assert "move_red_cube" in card  # the task is still shown above its sub-goals
        await pilot.press("s")  # skip: task 2 starts
        await wait_for(pilot, lambda: app.lab.task_id == 1 and app.lab.stage == "proposal", what="task 2")
        assert "sub-goals" not in str(app.lab.task_card.render())


def test_checks_read_like_calls():
    assert readable_check({"check": "on_top", "a": "cube_yellow", "b": "cube_blue", "tol": 0.01}) == \
        "on_top(cube_yellow, cube_blue)"
    assert readable_check({"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.02}) == \
        "near_xy(cube_red, [0.5, 0.1], tol=0.02)"
    assert readable_check({"check": "mystery", "x": 1}) == "mystery(x=1)"
