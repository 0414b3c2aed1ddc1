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
