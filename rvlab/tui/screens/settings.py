"""Settings: every setting rvlab.toml accepts (the fields come from `rvlab.config`'s dataclasses, see
`rvlab.tui.settings_fields`), grouped under the file's table headers ([llm], [loop]…: several tables have a
`retries` or a `model`). Apply (ctrl+s) uses them from the next run; save (ctrl+w) also writes to rvlab.toml
what the person changed in the lab, and nothing else: not the defaults, not one-off flags such as --llm.

The filter (/) narrows the rows to the keys containing its words. The Ollama server is asked for its models
only when the backend may use it (ollama, auto) or the person asks (ctrl+l): `--llm scripted` sends nothing
to any host. Secret fields (API keys) are left out of Tab's round, so typing never lands unseen in one; a
click edits them."""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Grid, VerticalScroll
from textual.events import Click
from textual.screen import Screen
from textual.suggester import SuggestFromList
from textual.widget import Widget
from textual.widgets import Input, Label, Select, Static

from rvlab.config import ConfigError, Settings, set_dotted, validate
from rvlab.tui import keymap
from rvlab.tui.settings_fields import (SettingField, as_text, changed_keys, copy_settings, get_value,
                                       setting_fields)
from rvlab.tui.widgets.footer import LabFooter

HELP = {  # what a value means, where the type alone does not say
    "sim.realtime": "0 = flat out, 1 = real time",
    "sim.seed": "empty: the scene's own layout",
    "sim.scene": "a scene name or the path of a scene TOML",
    "loop.curriculum": "ladder: built-in tasks, no LLM call",
    "loop.reflection": "when_checks_fail saves a call",
    "loop.reuse": "direct: a covered task runs its library skill, no planner call",
    "llm.openai_base_url": "an OpenAI-compatible /v1 URL",
}


def wid(key: str) -> str:
    """A widget id for a dotted settings key (ids may not contain dots)."""
    return "set-" + key.replace(".", "__")


def key_of(widget_id: str) -> str:
    return widget_id.removeprefix("set-").replace("__", ".")


PROBED_BACKENDS = ("ollama", "auto")
"""Backends that may talk to the Ollama server: only for these does opening Settings ask it for its models."""


class SecretInput(Input):
    """A masked field (an API key) outside Tab's round: typed text is invisible, so it is edited only on
    purpose, by a click; it leaves the round again when focus moves on."""

    def on_mount(self) -> None:
        self.can_focus = False

    def on_click(self, event: Click) -> None:
        if not self.has_focus:
            self.can_focus = True
            self.focus()

    def on_blur(self) -> None:
        self.can_focus = False


def field_widget(field: SettingField, value: Any) -> Widget:
    if field.choices or field.base is bool:
        options = [(c, c) for c in field.choices] if field.choices else [("true", True), ("false", False)]
        return Select(options, value=value, allow_blank=False, id=wid(field.key), compact=True,
                      tooltip=HELP.get(field.key), classes="settings-value")
    kind = "integer" if field.base is int else "number" if field.base is float else "text"
    placeholder = HELP.get(field.key, "(none)" if field.optional else "")
    if field.secret:
        return SecretInput(as_text(field, value), password=True, id=wid(field.key), compact=True,
                           placeholder="secret, hidden as you type: click to set", classes="settings-value",
                           tooltip="not in Tab's round: click to edit")
    return Input(as_text(field, value), type=kind, placeholder=placeholder, id=wid(field.key), compact=True,
                 tooltip=HELP.get(field.key), classes="settings-value")


def section_title(section: str) -> Text:
    """The rvlab.toml table a row belongs to, as the file writes it (plain text: `[llm]` is not markup)."""
    return Text("top level (no table)" if section == "general" else f"[{section}]")


def matches(field: SettingField, words: list[str]) -> bool:
    """Whether a row stays under the filter: every word in its dotted key or its help text."""
    hay = f"{field.key} {HELP.get(field.key, '')}".lower()
    return all(w in hay for w in words)


def _scene_names() -> list[str]:
    try:
        from rvlab.sim.scene import scene_files

        return sorted(scene_files())
    except Exception:
        return []


class SettingsScreen(Screen):
    BINDINGS = keymap.SETTINGS_BINDINGS

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.models: list[str] = []

    def compose(self) -> ComposeResult:
        s: Settings = self.app.settings
        yield Static("settings", id="settings-status", classes="screen-status")
        yield Input(placeholder="filter: type words of a setting's name (e.g. retries, planner model), / comes "
                    "back here", id="settings-filter", compact=True)
        with VerticalScroll(id="settings-form"):
            yield Static("", id="settings-problems", classes="dialog-help")
            yield Static("", id="settings-models", classes="dialog-help")
            sections: dict[str, list[SettingField]] = {}
            for f in setting_fields():
                sections.setdefault(f.section, []).append(f)
            for section, fields in sections.items():
                yield Label(section_title(section), classes="settings-section", id=f"section-{wid(section)}")
                with Grid(classes="settings-grid", id=f"grid-{wid(section)}"):
                    for f in fields:
                        yield Label(f.name, classes="settings-label", id=f"label-{wid(f.key)}")
                        yield field_widget(f, get_value(s, f.key))
        yield LabFooter()

    def on_mount(self) -> None:
        self.show_hint()
        scene = self.query_one("#" + wid("sim.scene"), Input)
        scene.suggester = SuggestFromList(_scene_names(), case_sensitive=False)
        backend = self.app.settings.llm.backend
        if backend in PROBED_BACKENDS:
            self.action_list_models()
        else:
            host = self.app.settings.llm.ollama_host
            self.query_one("#settings-models", Static).update(Text(
                f"backend {backend}: no model server is asked (ctrl+l asks the Ollama server at {host} for its "
                "models)", style="italic"))

    # -- filter ---------------------------------------------------------------------------------------------

    def action_focus_filter(self) -> None:
        self.query_one("#settings-filter", Input).focus()

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "settings-filter":
            event.stop()
            self.apply_filter(event.value)

    def apply_filter(self, text: str) -> int:
        """Show only the rows whose key (or help) holds every word of `text`, and the headers of their
        tables; returns how many rows are shown."""
        words = text.lower().split()
        shown_in: dict[str, int] = {}
        for f in setting_fields():
            keep = matches(f, words)
            self.query_one("#" + wid(f.key)).display = keep
            self.query_one(f"#label-{wid(f.key)}").display = keep
            shown_in[f.section] = shown_in.get(f.section, 0) + keep
        for section, n in shown_in.items():
            self.query_one(f"#section-{wid(section)}").display = n > 0
            self.query_one(f"#grid-{wid(section)}").display = n > 0
        total = sum(shown_in.values())
        if words:
            self.say(f"{total} of {len(setting_fields())} settings match “{text.strip()}” · esc clears the filter")
        else:
            self.show_hint()
        return total

    def show_hint(self) -> None:
        self.say("ctrl+s applies from the next run (ctrl+n starts one) · ctrl+w also saves to rvlab.toml · "
                 "ctrl+l lists the server's models · / filters")

    def say(self, text: str, style: str = "") -> None:
        self.query_one("#settings-status", Static).update(Text(text, style=style))

    def action_back(self) -> None:
        """Esc: clears the filter first (so the whole form is back), then goes back to the lab."""
        box = self.query_one("#settings-filter", Input)
        if box.value:
            box.value = ""
            self.set_focus(None)
            return
        self.app.action_show_mode("lab")

    # -- models ---------------------------------------------------------------------------------------------

    def action_list_models(self) -> None:
        host = self.query_one("#" + wid("llm.ollama_host"), Input).value.strip()
        self.query_one("#settings-models", Static).update(Text(f"asking {host} for its models…", style="italic"))
        self._list_models(host)

    @work(thread=True, exclusive=True, group="settings-models", exit_on_error=False)
    def _list_models(self, host: str) -> None:
        from rvlab.agents.llm import probe_ollama

        try:
            probe = probe_ollama(host)
        except Exception as exc:  # the probe is documented not to raise; be safe anyway
            self.app.defer(self._show_models, None, f"cannot ask {host}: {exc}")
            return
        if not probe.answered:
            self.app.defer(self._show_models, None, f"no Ollama server answers at {host} (start it with "
                                      f"`ollama serve`; with backend auto the lab uses the scripted stand-in)")
        elif probe.models is None:
            self.app.defer(self._show_models, None, f"Ollama at {host} answered but did not list models")
        else:
            self.app.defer(self._show_models, probe.models, "")

    def _show_models(self, models: list[str] | None, message: str) -> None:
        if not self.is_mounted or not self.query("#settings-models"):
            return  # the lab closed while the server was asked
        box = self.query_one("#settings-models", Static)
        if models is None:
            box.update(Text(message, style="yellow"))
            return
        self.models = models
        suggester = SuggestFromList(models, case_sensitive=False)
        for inp in self.query(Input):
            if inp.id and inp.id.endswith("model"):
                inp.suggester = suggester
        box.update(Text("models on the server (type to complete): " + (", ".join(models) or "none pulled; "
                        "`ollama pull qwen2.5-coder:1.5b`"), style="green" if models else "yellow"))

    # -- apply / save -----------------------------------------------------------------------------------------

    def values(self) -> dict[str, Any]:
        """What the form shows, per dotted key (text of an Input, value of a Select)."""
        out: dict[str, Any] = {}
        for widget in self.query(".settings-value"):
            if widget.id and widget.id.startswith("set-"):
                value = widget.value
                out[key_of(widget.id)] = value.strip() if isinstance(value, str) else value
        return out

    def build(self) -> tuple[Settings | None, dict[str, Any], str]:
        """The settings with the form's edits, the keys that changed (new values), or a problem line. Only the
        fields whose text differs from the current value are parsed, so an untouched field never changes."""
        current: Settings = self.app.settings
        new = copy_settings(current)
        values = self.values()
        try:
            for f in setting_fields():
                shown = values.get(f.key)
                old = get_value(current, f.key)
                if shown is None or shown == old or shown == as_text(f, old):
                    continue
                set_dotted(new, f.key, shown, f"setting {f.key}")
            validate(new)
            if (new.sim.scene, new.sim.seed) != (current.sim.scene, current.sim.seed):
                from rvlab.sim.scene import SceneError, load_scene

                try:
                    load_scene(new.sim.scene, new.sim.seed)
                except SceneError as exc:
                    raise ConfigError(f"setting sim.scene: {exc}") from None
        except ConfigError as exc:
            return None, values, str(exc)
        return new, changed_keys(current, new), ""

    def action_apply(self) -> bool:
        new, changed, problem = self.build()
        box = self.query_one("#settings-problems", Static)
        if new is None:
            box.update(Text("✗ " + problem, style="red"))
            return False
        box.update("")
        self.app.apply_settings(new, changed)
        return True

    def action_save(self) -> None:
        from rvlab.config import config_file
        from rvlab.tui.settings_file import save

        if not self.action_apply():
            return
        changes: dict[str, Any] = self.app.person_changes
        path = config_file()
        if not changes:
            self.app.notify(f"nothing to save: you changed no setting here ({path} is unchanged)", title="settings")
            return
        try:
            save(path, dict(changes))
        except Exception as exc:
            self.query_one("#settings-problems", Static).update(Text(f"✗ cannot write {path}: {exc}", style="red"))
            return
        self.app.notify(f"saved {len(changes)} setting(s) you changed to {path}: " + ", ".join(sorted(changes)),
                        title="settings")
