"""Skills: the library as a table, the selected skill's code and call tree, semantic search as you type, a
filter by words (f) and a sort (s, or a click on a column header), re-verify, delete, export. Library calls run in thread workers (the library is thread-safe); the first
search loads the embedding model, which the screen says."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.timer import Timer
from textual.widgets import DataTable, Input, Static, TextArea

from rvlab.tui import keymap
from rvlab.tui.errors import describe
from rvlab.tui.widgets.call_tree import CallTree
from rvlab.tui.widgets.footer import LabFooter
from rvlab.tui.widgets.skill_table import SkillTable

SEARCH_DELAY_S = 0.3
SEARCH_K = 10


def search_status(shown: int, hits: int, query: str, k: int = SEARCH_K) -> str:
    """What a search shows, in words: a search by meaning ranks every skill, so all of them "match"; fewer
    hits than asked for means the whole library is listed, closest first."""
    if not shown:
        return f"no skills to rank against “{query}”"
    if hits < k:
        return f"all {shown} skills, closest to “{query}” first"
    return f"the {shown} skills closest to “{query}”"


class SkillsScreen(Screen):
    BINDINGS = keymap.SKILLS_BINDINGS

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self._timer: Timer | None = None
        self.records: list[Any] = []
        self.query_text = ""
        self.shown_ref: str | None = None
        self._shown_query: str | None = None  # the query of the listing shown ("" = all skills)
        self.busy = ""
        self._status = "skills"  # the listing's own status line (`_say_view` adds the sort and filter)

    def compose(self) -> ComposeResult:
        yield Static("skills", id="skills-status", classes="screen-status")
        yield Input(placeholder="search skills by meaning: type to search, / to come back here, esc to go back",
                    id="skills-search")
        yield Input(placeholder="filter: words in the name, tags or description (f comes here, esc clears)",
                    id="skills-filter", compact=True)
        with Horizontal(id="skills-main"):
            yield SkillTable(id="skills-table")
            with Vertical(id="skill-detail"):
                yield Static("", id="skill-meta")
                yield TextArea.code_editor("", language="python", read_only=True, id="skill-code")
                yield CallTree(id="skill-tree")
        yield LabFooter()

    # -- library access ---------------------------------------------------------------------------------------

    @property
    def library(self) -> Any:
        return getattr(self.app, "library", None)

    def say(self, text: str, style: str = "") -> None:
        self.query_one("#skills-status", Static).update(Text(text, style=style))

    def on_screen_resume(self) -> None:
        self.reload()

    def on_session_ready(self) -> None:
        self.reload()

    def on_skill_stored(self) -> None:
        self.reload()

    def reload(self) -> None:
        if self.library is None:
            self.say("the library opens with the session… (starting)", "italic")
            return
        if self.query_text:
            self.search(self.query_text)
        else:
            self.load_all()

    def action_reload(self) -> None:
        self.reload()

    @work(thread=True, exclusive=True, group="skills-list", exit_on_error=False)
    def load_all(self) -> None:
        library = self.library
        try:
            records = library.list()
        except Exception as exc:
            self.app.defer(self.app.show_problem, describe(exc, self.app.log_path))
            return
        self.app.defer(self._show, records, None, f"{len(records)} skills in {library.root}", "")

    def _show(self, records: list[Any], scores: dict[str, float] | None, status: str, query: str) -> None:
        self.records = records
        table = self.query_one(SkillTable)
        table.show(records, scores, keep=query == self._shown_query)
        self._shown_query = query
        self._status = status
        self._say_view()
        self._show_detail(table.selected_ref)

    # -- sort and filter ------------------------------------------------------------------------------------

    def _say_view(self) -> None:
        """The listing's status, with the sort and the filter when set (`2 of 5` shown)."""
        table = self.query_one(SkillTable)
        view = table.view.describe(len(table.refs), table.total)
        self.say(self._status + (f"  ·  {view}" if view else ""))

    def action_sort(self) -> None:
        table = self.query_one(SkillTable)
        table.view.next_sort()
        table.rewrite()
        self._say_view()

    def on_skill_table_view_changed(self, event: SkillTable.ViewChanged) -> None:
        self._say_view()

    def action_focus_filter(self) -> None:
        self.query_one("#skills-filter", Input).focus()

    NARROW_BELOW = 120
    """Columns under which the detail goes below the table (the table's columns need the whole width)."""

    def on_resize(self, event: Any) -> None:
        self.set_class(event.size.width < self.NARROW_BELOW, "-narrow")

    # -- search -------------------------------------------------------------------------------------------------

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "skills-filter":
            table = self.query_one(SkillTable)
            table.view.set_filter(event.value)
            table.rewrite()
            self._say_view()
            return
        if event.input.id != "skills-search":
            return
        self.query_text = event.value.strip()
        if self._timer is not None:
            self._timer.stop()
        self._timer = self.set_timer(SEARCH_DELAY_S, self._search_now)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "skills-search":
            event.stop()
            self._search_now()
            self.query_one(SkillTable).focus()

    def _search_now(self) -> None:
        self._timer = None
        if self.library is None:
            self.say("the library is not open yet", "italic")
        elif self.query_text:
            self.search(self.query_text)
        else:
            self.load_all()

    @work(thread=True, exclusive=True, group="skills-search", exit_on_error=False)
    def search(self, query: str) -> None:
        library = self.library
        if not getattr(library, "vectors_ready", False):  # the model is still loading (or not started)
            self.app.defer(self.say, "loading embedding model… (first search only)", "italic")
        try:
            hits = library.search(query, k=SEARCH_K)
            records = []
            for h in hits:
                try:
                    records.append(library.get(h.name, h.version))
                except Exception:
                    continue
        except Exception as exc:
            self.app.defer(self.say, f"search failed: {exc}", "red")
            self.app.defer(self.app.show_problem, describe(exc, self.app.log_path))
            return
        if query != self.query_text:
            return  # a newer query is on its way
        scores = {f"{h.name}@{h.version}": h.score for h in hits}
        self.app.defer(self._show, records, scores, search_status(len(records), len(hits), query), query)

    def action_focus_search(self) -> None:
        self.query_one("#skills-search", Input).focus()

    def action_back(self) -> None:
        """Esc: clears the search or filter being typed in first, then goes back to the lab."""
        box = self.focused
        if isinstance(box, Input) and box.id in ("skills-search", "skills-filter") and box.value:
            box.value = ""
            return
        self.app.action_show_mode("lab")

    # -- detail -----------------------------------------------------------------------------------------------

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.data_table.id == "skills-table" and event.row_key is not None:
            self._show_detail(str(event.row_key.value))

    def _show_detail(self, ref: str | None) -> None:
        self.shown_ref = ref
        code = self.query_one("#skill-code", TextArea)
        tree = self.query_one(CallTree)
        meta = self.query_one("#skill-meta", Static)
        if ref is None or self.library is None:
            code.load_text("")
            tree.show_node(None)
            meta.update("")
            return
        from rvlab.library.deps import call_tree

        library = self.library
        try:
            record = library.get(ref)
            source = library.read_source(record.name, record.version)
            node = call_tree(library, ref)
        except Exception as exc:
            meta.update(Text(f"cannot read {ref}: {exc}", style="red"))
            return
        text = Text()
        text.append(record.ref, style="bold")
        text.append(f"  {record.status}", style={"verified": "green", "failed": "red"}.get(record.status, "dim"))
        text.append(f"  uses {record.uses}, successes {record.successes}\n", style="dim")
        text.append(record.description)
        if record.kwargs:
            text.append("\nargs: " + ", ".join(k.name + ("" if k.required else f"={k.default!r}")
                                              for k in record.kwargs), style="dim")
        meta.update(text)
        code.load_text(source)
        tree.show_node(node)

    # -- actions ------------------------------------------------------------------------------------------------

    def on_descendant_focus(self) -> None:
        self.refresh_bindings()

    def on_descendant_blur(self) -> None:
        self.refresh_bindings()

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        typing = self.focused is not None and self.focused.id in ("skills-search", "skills-filter")
        if typing and action in ("reverify", "delete", "export", "focus_search", "focus_filter", "sort"):
            return False  # the keys type into the search box (Enter or Tab goes to the table)
        if action in ("reverify", "delete", "export"):
            if self.library is None:
                return None
            if action == "reverify" and getattr(self.app, "executing", False):
                return None  # one simulation at a time on two cores
        return True

    def action_reverify(self) -> None:
        table = self.query_one(SkillTable)
        ref = table.selected_ref
        if ref is None:
            return
        self.say(f"re-verifying {ref} in the sandbox…", "italic")
        self._reverify(ref)

    @work(thread=True, exclusive=True, group="skills-verify", exit_on_error=False)
    def _reverify(self, ref: str) -> None:
        from rvlab.library.verification import verify_stored

        try:
            results = verify_stored(self.library, [ref], self.app.settings, 0)
        except Exception as exc:
            self.app.defer(self.app.show_problem, describe(exc, self.app.log_path))
            self.app.defer(self.say, f"re-verify of {ref} failed to run", "red")
            return
        _, verification, skipped = results[0]
        if skipped:
            msg, sev = f"{ref}: skipped ({skipped})", "warning"
        elif verification.ok:
            msg, sev = f"{ref}: passed", "information"
        else:
            msg, sev = f"{ref}: FAILED ({verification.ended}: {verification.error})", "error"
        self.app.defer(self.app.notify, msg, title="re-verify", severity=sev)
        self.app.defer(self.reload)

    def action_delete(self) -> None:
        from rvlab.tui.screens.dialogs import ConfirmModal

        ref = self.query_one(SkillTable).selected_ref
        if ref is None:
            return

        def done(yes: bool | None) -> None:
            if yes:
                self._delete(ref)

        self.app.push_screen(ConfirmModal(f"Delete {ref} from the library?", yes="Delete"), done)

    @work(thread=True, group="skills-write", exit_on_error=False)
    def _delete(self, ref: str) -> None:
        try:
            removed = self.library.remove(ref)
        except Exception as exc:
            self.app.defer(self.app.show_problem, describe(exc, self.app.log_path))
            return
        self.app.defer(self.app.notify, f"deleted {', '.join(r.ref for r in removed) or ref}",
                                  title="skills")
        self.app.defer(self.reload)

    def action_export(self) -> None:
        from rvlab.tui.screens.dialogs import AskModal

        default = str(Path.cwd() / "rvlab-skills.tar.gz")

        def done(path: str | None) -> None:
            if path:
                self._export(path)

        self.app.push_screen(AskModal("Export the library to", default, help_text="a .tar.gz archive; Enter "
                                      "to write it, Escape to cancel"), done)

    @work(thread=True, group="skills-write", exit_on_error=False)
    def _export(self, path: str) -> None:
        from rvlab.library.archive import export_library

        target = Path(path).expanduser()
        try:
            if not target.parent.is_dir():
                raise FileNotFoundError(f"{target.parent}: no such directory")
            n_skills, n_versions = export_library(self.library, target)
        except Exception as exc:
            self.app.defer(self.app.show_problem, describe(exc, self.app.log_path))
            return
        self.app.defer(self.app.notify, f"wrote {n_skills} skills ({n_versions} versions) to {target}",
                                  title="export")
