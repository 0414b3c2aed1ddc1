"""Runs: the history of tasks and attempts (tokens, LLM latency, execution time), small charts of success and
tokens per task, and any past attempt's code, logs and verdict. The current run is live (fed by the app)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Static

from rvlab.tui import keymap
from rvlab.tui.widgets.footer import LabFooter
from rvlab.tui.history import RunHistory, list_runs, load_run, task_number
from rvlab.tui.widgets.charts import MiniChart


def _ok(v: bool | None) -> Text:
    return Text("–", style="dim") if v is None else Text("✓", style="green") if v else Text("✗", style="red")


class RunsScreen(Screen):
    BINDINGS = keymap.RUNS_BINDINGS

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.runs: dict[str, RunHistory] = {}
        self.selected_run: str | None = None
        self.attempt_keys: list[tuple[int, int]] = []

    def compose(self) -> ComposeResult:
        yield Static("runs", id="runs-status", classes="screen-status")
        with Horizontal(id="runs-main"):
            with Vertical(id="runs-left"):
                runs: DataTable = DataTable(id="runs-table", cursor_type="row", zebra_stripes=True)
                yield runs
                with Horizontal(id="runs-charts"):
                    yield MiniChart("success per task", id="chart-success")
                    yield MiniChart("tokens per task", id="chart-tokens")
            attempts: DataTable = DataTable(id="attempts-table", cursor_type="row", zebra_stripes=True)
            yield attempts
        yield LabFooter()

    def on_mount(self) -> None:
        self.query_one("#runs-table", DataTable).add_columns("run", "backend", "tasks", "ok", "tokens")
        self.query_one("#attempts-table", DataTable).add_columns("task", "name", "try", "ok", "ended", "tokens",
                                                                  "LLM s", "exec s", "sim s")

    def on_screen_resume(self) -> None:
        self.reload()

    def action_reload(self) -> None:
        self.reload()

    def action_back(self) -> None:
        self.app.action_show_mode("lab")

    def reload(self) -> None:
        self._load(self.app.settings.runs_dir)

    @work(thread=True, exclusive=True, group="runs-load", exit_on_error=False)
    def _load(self, runs_dir: Path) -> None:
        runs: dict[str, RunHistory] = {}
        for path in list_runs(runs_dir)[:50]:
            try:
                runs[path.name] = load_run(path)
            except Exception:
                continue
        self.app.defer(self._show_runs, runs)

    def _show_runs(self, loaded: dict[str, RunHistory]) -> None:
        live: RunHistory | None = getattr(self.app, "history", None)
        self.runs = dict(loaded)
        if live is not None and live.run_id:
            self.runs[live.run_id] = live
        table = self.query_one("#runs-table", DataTable)
        table.clear()
        order = sorted(self.runs, reverse=True)
        for run_id in order:
            h = self.runs[run_id]
            label = Text(run_id + (" (live)" if h is live else ""), style="bold" if h is live else "")
            table.add_row(label, h.backend, str(h.n_tasks), str(h.n_success), str(h.total_tokens), key=run_id)
        self.query_one("#runs-status", Static).update(
            f"{len(order)} run{'' if len(order) == 1 else 's'} in {self.app.settings.runs_dir}  ·  "
            "o or Enter opens an attempt")
        if order:
            self.selected_run = self.selected_run if self.selected_run in self.runs else order[0]
            self._show_run(self.selected_run)

    def refresh_live(self) -> None:
        """Called by the app after each event of the current run (cheap: only redraws when shown)."""
        live = getattr(self.app, "history", None)
        if live is None or not live.run_id or not self.is_current:
            return
        if live.run_id not in self.runs:
            self._show_runs({k: v for k, v in self.runs.items() if v is not live})
        elif self.selected_run == live.run_id:
            self._show_run(live.run_id)

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.data_table.id == "runs-table" and event.row_key is not None:
            self.selected_run = str(event.row_key.value)
            self._show_run(self.selected_run)

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        if event.data_table.id == "attempts-table":
            self.action_open_attempt()

    def _show_run(self, run_id: str | None) -> None:
        history = self.runs.get(run_id or "")
        table = self.query_one("#attempts-table", DataTable)
        cursor = table.cursor_row
        table.clear()
        self.attempt_keys = []
        if history is None:
            return
        for task in history.ordered_tasks():
            rows = [task.attempts[k] for k in sorted(task.attempts)] or [None]
            for a in rows:
                if a is None:
                    table.add_row(str(task_number(task.task_id)), task.name, "–", _ok(task.success), "",
                                  str(task.tokens), f"{task.llm_latency_s:.1f}", "", "")
                    self.attempt_keys.append((task.task_id, 0))
                    continue
                table.add_row(str(task_number(task.task_id)), task.name, str(a.attempt), _ok(a.success), a.ended,
                              str(a.tokens), f"{a.llm_latency_s:.1f}",
                              "" if a.exec_wall_s is None else f"{a.exec_wall_s:.1f}",
                              "" if a.sim_time_s is None else f"{a.sim_time_s:.1f}")
                self.attempt_keys.append((task.task_id, a.attempt))
        if cursor is not None and 0 <= cursor < table.row_count:
            table.move_cursor(row=cursor, animate=False)
        succ = history.success_series()
        self.query_one("#chart-success", MiniChart).set_values(
            succ, f"{history.n_success}/{history.n_tasks}" if history.n_tasks else "")
        self.query_one("#chart-tokens", MiniChart).set_values(history.tokens_series(), f"{history.total_tokens} total")

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "open_attempt":
            return bool(self.attempt_keys) or None
        return True

    def action_open_attempt(self) -> None:
        from rvlab.tui.screens.attempt import AttemptModal

        history = self.runs.get(self.selected_run or "")
        table = self.query_one("#attempts-table", DataTable)
        if history is None or table.cursor_row is None or not (0 <= table.cursor_row < len(self.attempt_keys)):
            return
        task_id, attempt = self.attempt_keys[table.cursor_row]
        task = history.tasks.get(task_id)
        if task is None or attempt not in task.attempts:
            self.app.notify("this task has no attempt to show", severity="warning")
            return
        self.app.push_screen(AttemptModal(task, task.attempts[attempt]))
