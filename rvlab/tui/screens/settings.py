"""Settings: backend, host, model per role (listing the models the Ollama server has), temperatures,
retries, top-k, sim speed, verdict policy. Apply (ctrl+s) uses them from the next run; save (ctrl+w) also
writes them to rvlab.toml."""

from __future__ import annotations

import copy
from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Grid, VerticalScroll
from textual.screen import Screen
from textual.suggester import SuggestFromList
from textual.widgets import Footer, Input, Label, Select, Static

from rvlab.config import ROLES, ConfigError, Settings, set_dotted, validate
from rvlab.tui import keymap

BACKENDS = ("auto", "ollama", "openai", "replay", "scripted")
POLICIES = ("checks_veto", "checks_only", "critic_only", "both_agree")
SPEEDS = (("1x (real time)", 1.0), ("2x", 2.0), ("5x", 5.0), ("flat out", 0.0))


def wid(key: str) -> str:
    """A widget id for a dotted settings key (ids may not contain dots)."""
    return "set-" + key.replace(".", "__")


def key_of(widget_id: str) -> str:
    return widget_id.removeprefix("set-").replace("__", ".")


def speed_choice(realtime: float) -> float:
    values = [v for _, v in SPEEDS]
    return realtime if realtime in values else min(values, key=lambda v: abs(v - realtime))


class SettingsScreen(Screen):
    BINDINGS = keymap.SETTINGS_BINDINGS

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.models: list[str] = []

    def compose(self) -> ComposeResult:
        s: Settings = self.app.settings
        yield Static("settings", id="settings-status", classes="screen-status")
        with VerticalScroll(id="settings-form"):
            with Grid(classes="settings-grid"):
                yield Label("LLM backend")
                yield Select([(b, b) for b in BACKENDS], value=s.llm.backend, allow_blank=False, id=wid("llm.backend"),
                             compact=True)
                yield Label("Ollama host")
                yield Input(s.llm.ollama_host, id=wid("llm.ollama_host"), compact=True)
                yield Label("default model")
                yield Input(s.llm.model, id=wid("llm.model"), compact=True)
                for role in ROLES:
                    yield Label(f"{role} model")
                    yield Input(s.llm.roles[role].model, placeholder="(the default model)",
                                id=wid(f"llm.roles.{role}.model"), compact=True)
                for role in ROLES:
                    yield Label(f"{role} temperature")
                    yield Input(str(s.llm.roles[role].temperature), type="number",
                                id=wid(f"llm.roles.{role}.temperature"), compact=True)
                yield Label("attempts per task")
                yield Input(str(s.loop.retries), type="integer", id=wid("loop.retries"), compact=True)
                yield Label("LLM request retries")
                yield Input(str(s.llm.retries), type="integer", id=wid("llm.retries"), compact=True)
                yield Label("skills retrieved (top-k)")
                yield Input(str(s.loop.top_k), type="integer", id=wid("loop.top_k"), compact=True)
                yield Label("sim speed")
                yield Select(list(SPEEDS), value=speed_choice(s.sim.realtime), allow_blank=False, id=wid("sim.realtime"),
                             compact=True)
                yield Label("verdict policy")
                yield Select([(p, p) for p in POLICIES], value=s.loop.verdict_policy, allow_blank=False,
                             id=wid("loop.verdict_policy"), compact=True)
            yield Static("", id="settings-models", classes="dialog-help")
            yield Static("", id="settings-problems", classes="dialog-help")
        yield Footer()

    def on_mount(self) -> None:
        self.say("ctrl+s applies from the next run (ctrl+n starts one) · ctrl+w also saves to rvlab.toml · "
                 "ctrl+l lists the server's models")
        self.action_list_models()

    def say(self, text: str, style: str = "") -> None:
        self.query_one("#settings-status", Static).update(Text(text, style=style))

    def action_back(self) -> None:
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
        out: dict[str, Any] = {}
        for inp in self.query(Input):
            if inp.id and inp.id.startswith("set-"):
                out[key_of(inp.id)] = inp.value.strip()
        for sel in self.query(Select):
            if sel.id and sel.id.startswith("set-"):
                out[key_of(sel.id)] = sel.value
        return out

    def build(self) -> tuple[Settings | None, dict[str, Any], str]:
        new = copy.deepcopy(self.app.settings)
        values = self.values()
        try:
            for key, value in values.items():
                set_dotted(new, key, value, f"setting {key}")
            validate(new)
        except ConfigError as exc:
            return None, values, str(exc)
        changed = {k: v for k, v in values.items() if _get(self.app.settings, k) != _get(new, k)}
        return new, {k: _get(new, k) for k in changed}, ""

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
        path = config_file()
        values = {k: _get(self.app.settings, k) for k in self.values()}
        try:
            save(path, values)
        except Exception as exc:
            self.query_one("#settings-problems", Static).update(Text(f"✗ cannot write {path}: {exc}", style="red"))
            return
        self.app.notify(f"saved to {path}", title="settings")


def _get(settings: Settings, dotted: str) -> Any:
    obj: Any = settings
    for part in dotted.split("."):
        obj = obj[part] if isinstance(obj, dict) else getattr(obj, part)
    return obj
