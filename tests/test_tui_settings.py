"""The Settings screen covers every setting rvlab.toml accepts (derived from rvlab.config's dataclasses) and
saves only what the person changed: not the defaults, not a one-off flag such as --llm (fake session)."""

from __future__ import annotations

import dataclasses
import tomllib

from textual.widgets import Input, Select

from rvlab.config import ROLES, Settings
from rvlab.tui.settings_fields import setting_fields
from test_tui_lab import make_app
from test_tui_support import async_test, wait_for

SIZE = (160, 48)


def _leaves(obj, prefix=""):
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(value, f"{prefix}{f.name}.")
        elif f.name == "roles":
            for role in ROLES:
                yield from _leaves(value[role], f"{prefix}roles.{role}.")
        else:
            yield prefix + f.name


def test_every_setting_is_a_field_with_its_allowed_values():
    keys = [f.key for f in setting_fields()]
    assert keys == list(_leaves(Settings()))
    for key in ("sim.scene", "sim.seed", "loop.curriculum", "loop.reflection", "llm.openai_base_url", "home"):
        assert key in keys
    fields = {f.key: f for f in setting_fields()}
    assert fields["loop.curriculum"].choices == ("llm", "ladder")
    assert fields["loop.reflection"].choices == ("always", "when_checks_fail")
    assert "scripted" in fields["llm.backend"].choices
    assert fields["llm.model"].choices == () and fields["sim.seed"].optional
    assert fields["llm.openai_api_key"].secret and fields["llm.roles.planner.stop"].is_list


async def _open(pilot, app):
    await pilot.press("f4")
    await wait_for(pilot, lambda: app.current_mode == "settings" and app.screen.query("#set-sim__scene"),
                   60, what="the settings screen")
    return app.screen


@async_test
async def test_save_writes_only_what_the_person_changed(tmp_path, monkeypatch):
    config = tmp_path / "rvlab.toml"
    config.write_text('[llm]\nmodel = "kept-model"\n')
    monkeypatch.setenv("RVLAB_CONFIG", str(config))
    app, _ = make_app(tmp_path, autostart=False)  # backend "scripted", as `--llm scripted` gives
    async with app.run_test(size=SIZE) as pilot:
        screen = await _open(pilot, app)
        assert screen.query_one("#set-llm__openai_base_url", Input).value == Settings().llm.openai_base_url
        screen.query_one("#set-loop__curriculum", Select).value = "ladder"
        screen.query_one("#set-loop__reflection", Select).value = "when_checks_fail"
        screen.query_one("#set-sim__seed", Input).value = "7"
        await pilot.press("ctrl+w")
        await wait_for(pilot, lambda: any("saved" in n.message for n in app._notifications), what="the save")
        assert app.settings.loop.curriculum == "ladder" and app.settings.sim.seed == 7
    data = tomllib.loads(config.read_text())
    assert data == {"llm": {"model": "kept-model"}, "loop": {"curriculum": "ladder",
                                                           "reflection": "when_checks_fail"}, "sim": {"seed": 7}}


@async_test
async def test_a_scene_that_does_not_load_is_refused_with_its_reason(tmp_path, monkeypatch):
    monkeypatch.setenv("RVLAB_CONFIG", str(tmp_path / "rvlab.toml"))
    app, _ = make_app(tmp_path, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await _open(pilot, app)
        screen.query_one("#set-sim__scene", Input).value = "nowhere"
        await pilot.press("ctrl+s")
        problem = str(screen.query_one("#settings-problems").render())
        assert "sim.scene" in problem and "nowhere" in problem and "scenes are" in problem
        assert app.settings.sim.scene == "tabletop" and not app.person_changes
        await pilot.press("ctrl+w")
        assert not (tmp_path / "rvlab.toml").exists()
        screen.query_one("#set-sim__scene", Input).value = "tabletop"
        await pilot.press("ctrl+w")  # nothing changed: nothing is written
        await wait_for(pilot, lambda: any("nothing to save" in n.message for n in app._notifications),
                       what="the notice")
        assert not (tmp_path / "rvlab.toml").exists()


@async_test
async def test_rows_sit_under_their_rvlab_toml_table_headers(tmp_path):
    app, _ = make_app(tmp_path, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await _open(pilot, app)
        headers = [str(label.render()) for label in screen.query(".settings-section")]
        for table in ("[llm]", "[sim]", "[sandbox]", "[loop]", "[library]", "[eval]", "[llm.roles.planner]"):
            assert table in headers, headers
        # the two `retries` rows are told apart by the header above each
        order = [w.id for w in screen.query(".settings-section, .settings-value")]
        assert order.index("section-set-llm") < order.index("set-llm__retries") < order.index("section-set-loop") \
            < order.index("set-loop__retries")


@async_test
async def test_a_scripted_backend_asks_no_model_server_until_asked(tmp_path):
    from fake_ollama import FakeOllama

    with FakeOllama(models=["qwen2.5-coder:1.5b"]) as fake:
        app, _ = make_app(tmp_path, autostart=False)  # backend "scripted", as `--llm scripted` gives
        app.settings.llm.ollama_host = fake.url
        async with app.run_test(size=SIZE) as pilot:
            screen = await _open(pilot, app)
            models = screen.query_one("#settings-models")
            await wait_for(pilot, lambda: "no model server is asked" in str(models.render()), what="the notice")
            assert fake.received == []
            await pilot.press("ctrl+l")  # asked: now the server is
            await wait_for(pilot, lambda: "qwen2.5-coder:1.5b" in str(models.render()), what="the models")
            assert [r.path for r in fake.received] and all(r.path.startswith("/api") for r in fake.received)


@async_test
async def test_tab_skips_secret_fields_and_shows_where_it_is(tmp_path):
    app, _ = make_app(tmp_path, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await _open(pilot, app)
        # Tab moves to the next widget of the focus chain, so a field is reached only from the one before it:
        # at every secret field, Tab from the field before lands on the next field that is no secret, and
        # shift+Tab from there comes back (a full round of Tab presses, one a second on a loaded machine
        # since every focus change restyles the screen, showed no more)
        fields = setting_fields()
        ids = [f"set-{f.key.replace('.', '__')}" for f in fields]
        secrets = {i for i, f in zip(ids, fields) if f.secret}
        assert secrets and not secrets & {w.id for w in screen.focus_chain}
        for k, field_id in enumerate(ids):
            if field_id not in secrets or (k and ids[k - 1] in secrets):
                continue
            before = screen.query_one(f"#{ids[k - 1]}")
            after = next(i for i in ids[k + 1:] if i not in secrets)
            before.focus()
            await wait_for(pilot, lambda: app.focused is before, what=f"{before.id} focused")
            await pilot.press("tab")
            assert app.focused.id == after, (field_id, app.focused.id)
            await pilot.press("shift+tab")
            assert app.focused is before, (field_id, app.focused.id)
        # the focused field is drawn differently from the others
        model, host = screen.query_one("#set-llm__model", Input), screen.query_one("#set-llm__ollama_host", Input)
        model.focus()
        await wait_for(pilot, lambda: model.styles.background != host.styles.background, what="the focus colour")
        # a click edits a secret on purpose
        key = screen.query_one("#set-llm__openai_api_key", Input)
        key.scroll_visible(animate=False)
        await pilot.pause()
        await pilot.click("#set-llm__openai_api_key")
        await wait_for(pilot, lambda: app.focused is key, what="the secret field focused by a click")


@async_test
async def test_the_filter_narrows_the_rows_and_esc_brings_them_back(tmp_path):
    app, _ = make_app(tmp_path, autostart=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await _open(pilot, app)
        assert app.focused.id == "settings-filter"  # type to filter at once, as on the Skills screen
        await pilot.press(*"retries")
        shown = {w.id for w in screen.query(".settings-value") if w.display}
        assert {"set-llm__retries", "set-loop__retries"} <= shown
        assert all("retries" in i for i in shown) and "set-llm__model" not in shown
        sections = {w.id for w in screen.query(".settings-section") if w.display}
        assert "section-set-llm" in sections and "section-set-loop" in sections
        assert "section-set-sandbox" not in sections
        assert f"{len(shown)} of {len(setting_fields())} settings match" in str(
            screen.query_one("#settings-status").render())
        await pilot.press("escape")  # clears the filter; a second esc would go back to the lab
        assert app.current_mode == "settings"
        assert all(w.display for w in screen.query(".settings-value"))
        assert app.focused is None
        await pilot.press("slash")  # comes back to the filter
        assert app.focused.id == "settings-filter" and screen.query_one("#settings-filter", Input).value == ""
        await pilot.press("escape", "escape")
        assert app.current_mode == "lab"
