"""The command palette (ctrl+p): the actions valid right now, on this screen and app-wide."""

from __future__ import annotations

from functools import partial
from typing import Any, Callable, Iterator

from textual.command import DiscoveryHit, Hit, Hits, Provider

SCREEN_NAMES = {"lab": "Lab", "skills": "Skills", "runs": "Runs", "settings": "Settings"}


def _key(key: str) -> str:
    return {"slash": "/", "delete": "del", "question_mark": "?"}.get(key, key)


class LabCommands(Provider):
    def _commands(self) -> Iterator[tuple[str, str, Callable[[], Any]]]:
        app: Any = self.app
        screen = self.screen
        # the screen the palette was opened on: its bindings that are enabled now
        seen: set[str] = set()
        for binding in getattr(screen, "BINDINGS", []):
            action = binding.action
            if action in seen or not binding.description:
                continue
            try:
                state = screen.check_action(action.split("(")[0], ())
            except Exception:
                state = False
            if not state:
                continue
            seen.add(action)
            name = SCREEN_NAMES.get(getattr(screen, "mode_name", ""), screen.__class__.__name__.removesuffix("Screen"))
            yield (f"{name}: {binding.description}", f"key {_key(binding.key)}", partial(screen.run_action, action))
        for mode, title in SCREEN_NAMES.items():
            if mode != app.current_mode:
                yield (f"Go to {title}", f"the {title} screen", partial(app.action_show_mode, mode))
        if app.check_action("new_run", ()):
            yield ("New run", "start a new learning run (cancels the current one)", app.action_new_run)
        if app.loop_running:
            yield ("Cancel run", "stop the learning loop; the world is restored", app.action_cancel_run)
        yield ("Help", "the workflow and every key (F1 or ?)", app.action_help)
        # Quit comes from Textual's own system commands (it calls app.action_quit, which asks during a run)

    async def discover(self) -> Hits:
        for name, help_text, callback in self._commands():
            yield DiscoveryHit(name, callback, help=help_text)

    async def search(self, query: str) -> Hits:
        matcher = self.matcher(query)
        for name, help_text, callback in self._commands():
            score = matcher.match(name)
            if score > 0:
                yield Hit(score, matcher.highlight(name), callback, help=help_text)
