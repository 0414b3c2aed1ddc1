"""Runs: the history of tasks and attempts (tokens, LLM latency, execution time), small charts of success and
tokens per task, and any past attempt's code, logs and verdict. The current run is live (fed by the app).
The attempts can be filtered by words (f: a task's name, how an attempt ended, ok or failed) and sorted (s
steps through tokens, LLM time, execution time, task; a click on a column header sorts by it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Input, Static

from rvlab.tui import keymap
from rvlab.tui.history import AttemptRow, RunHistory, TaskRow, list_runs, load_run, task_number
from rvlab.tui.table_view import TableView
from rvlab.tui.widgets.charts import MiniChart
from rvlab.tui.widgets.footer import LabFooter


def _ok(v: bool | None) -> Text:
    return Text("–", style="dim") if v is None else Text("✓", style="green") if v else Text("✗", style="red")


ATTEMPT_COLUMNS = ("task", "name", "try", "ok", "ended", "tokens", "LLM s", "exec s", "sim s")
Row = tuple[TaskRow, "AttemptRow | None"]


def row_text(row: Row) -> str:
    """What the filter looks in: the task's name, how the attempt ended, and ok / failed."""
    task, a = row
    success = task.success if a is None else a.success
    return f"{task.name} {a.ended if a else ''} {'ok' if success else 'failed' if success is not None else ''}"


def row_value(row: Row, column: str) -> object:
    """The value a column sorts by (None: listed last)."""
    task, a = row
    values: dict[str, object] = {
        "task": task.task_id, "name": task.name, "try": a.attempt if a else None,
        "ok": None if (a.success if a else task.success) is None else bool(a.success if a else task.success),
        "ended": (a.ended or None) if a else None, "tokens": a.tokens if a else task.tokens,
        "LLM s": a.llm_latency_s if a else task.llm_latency_s, "exec s": a.exec_wall_s if a else None,
        "sim s": a.sim_time_s if a else None}
    return values.get(column)


class RunsScreen(Screen):
    BINDINGS = keymap.RUNS_BINDINGS

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.runs: dict[str, RunHistory] = {}
        self.selected_run: str | None = None
        self.attempt_keys: list[tuple[int, int]] = []
        self._status = "runs"
        self.view = TableView(cycle=("tokens", "LLM s", "exec s", "task"),
                              descending=frozenset({"tokens", "LLM s", "exec s", "sim s", "ok"}))

    def compose(self) -> ComposeResult:
        yield Static("runs", id="runs-status", classes="screen-status")
        with Horizontal(id="runs-main"):
            with Vertical(id="runs-left"):
                runs: DataTable = DataTable(id="runs-table", cursor_type="row", zebra_stripes=True)
                yield runs
                with Horizontal(id="runs-charts"):
                    yield MiniChart("success per task", id="chart-success")
                    yield MiniChart("tokens per task", id="chart-tokens")
            with Vertical(id="runs-right"):
                yield Input(placeholder="filter attempts: words in the task's name, how it ended, ok or failed "
                            "(f comes here, esc clears)", id="runs-filter", compact=True)
                attempts: DataTable = DataTable(id="attempts-table", cursor_type="row", zebra_stripes=True)
                yield attempts
        yield LabFooter()

    def on_mount(self) -> None:
        self.query_one("#runs-table", DataTable).add_columns("run", "backend", "tasks", "ok", "tokens")
        table = self.query_one("#attempts-table", DataTable)
        for column in ATTEMPT_COLUMNS:
            table.add_column(column, key=column)

    def on_screen_resume(self) -> None:
        self.reload()

    def action_reload(self) -> None:
        self.reload()

    def action_back(self) -> None:
        """Esc: clears the filter first (when typing in it), then goes back to the lab."""
        box = self.query_one("#runs-filter", Input)
        if self.focused is box and box.value:
            box.value = ""
            return
        self.app.action_show_mode("lab")

    # -- sort and filter ----------------------------------------------------------------------------------

    def action_focus_filter(self) -> None:
        self.query_one("#runs-filter", Input).focus()

    def action_sort(self) -> None:
        self.view.next_sort()
        self._show_run(self.selected_run)

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "runs-filter":
            self.view.set_filter(event.value)
            self._show_run(self.selected_run)

    def on_data_table_header_selected(self, event: DataTable.HeaderSelected) -> None:
        if event.data_table.id == "attempts-table":
            self.view.click(str(event.column_key.value))
            self._show_run(self.selected_run)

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
        self._status = (f"{len(order)} run{'' if len(order) == 1 else 's'} in {self.app.settings.runs_dir}  ·  "
                        "o or Enter opens an attempt")
        self.query_one("#runs-status", Static).update(self._status)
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
        rows: list[Row] = [(task, a) for task in history.ordered_tasks()
                           for a in ([task.attempts[k] for k in sorted(task.attempts)] or [None])]
        shown = self.view.apply(rows, row_text, row_value)
        self._say_view(len(shown), len(rows))
        for task, a in shown:  # one row an attempt (a task without attempts: one row of its own)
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

    def _say_view(self, shown: int, total: int) -> None:
        view = self.view.describe(shown, total)
        self.query_one("#runs-status", Static).update(self._status + (f"  ·  {view}" if view else ""))

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        typing = self.focused is not None and self.focused.id == "runs-filter"
        if typing and action in ("open_attempt", "focus_filter", "sort"):
            return False  # the keys type into the filter (Enter or Tab goes to the table)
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
