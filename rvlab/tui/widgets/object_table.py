"""Live object positions and the gripper state, from observation dicts."""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import DataTable, Static


NAME_WIDTH = 16  # as #world-side's width in lab.tcss allows
COORD_WIDTH = 6  # "+0.450"


def _f(v: Any) -> str:
    try:
        return f"{float(v):+.3f}"
    except (TypeError, ValueError):
        return "?"


def _pct(v: Any) -> str:
    try:
        return f"{float(v) * 100:.0f}%"
    except (TypeError, ValueError):
        return "?"


class ObjectTable(Vertical):
    """`update_observation(obs)`: one row per object (x, y, z in metres), the gripper line above."""

    def __init__(self, **kw: Any) -> None:
        super().__init__(**kw)
        self.observation: dict[str, Any] | None = None
        self.border_title = "objects"

    def compose(self) -> ComposeResult:
        yield Static("gripper: –", id="gripper")
        table: DataTable = DataTable(id="objects-table", cursor_type="none", zebra_stripes=True)
        # fixed widths (names to NAME_WIDTH, coordinates as +0.000): DataTable sizes auto columns only when it is
        # next idle, and rows drawn before that kept the header's widths until a cell changed
        table.add_column("object", width=NAME_WIDTH, key="object")
        for axis in ("x", "y", "z"):
            table.add_column(axis, width=COORD_WIDTH, key=axis)
        yield table

    def update_observation(self, obs: dict[str, Any]) -> None:
        self.observation = obs
        width = obs.get("gripper_width")
        holding = obs.get("holding")
        ee = obs.get("ee_position") or []
        line = Text("gripper ", style="bold")
        line.append(f"{float(width) * 100:.1f} cm" if isinstance(width, (int, float)) else "?")
        line.append("  holding ", style="bold")
        line.append(str(holding) if holding else "nothing", style="green" if holding else "dim")
        if len(ee) == 3:
            line.append("\nee ", style="bold")
            line.append(" ".join(_f(v) for v in ee))
        t = obs.get("sim_time_s")
        if isinstance(t, (int, float)):
            line.append(f"  t={t:.1f}s", style="dim")
        for name, joint in (obs.get("articulated") or {}).items():  # drawers and lids: only where a scene has them
            line.append(f"\n{name} ", style="bold")
            line.append(f"{_pct(joint.get('open_fraction'))} open, joint {_f(joint.get('joint_position'))}")
        self.query_one("#gripper", Static).update(line)
        table = self.query_one("#objects-table", DataTable)
        objects = obs.get("objects") or {}
        existing = {str(k.value) for k in table.rows}
        if existing != set(objects):
            table.clear()
            for name, o in objects.items():
                p = o.get("position") or [None] * 3
                table.add_row(self._label(name, o, holding), _f(p[0]), _f(p[1]), _f(p[2]), key=name)
            return
        for name, o in objects.items():
            p = o.get("position") or [None] * 3
            values = (self._label(name, o, holding), _f(p[0]), _f(p[1]), _f(p[2]))
            for col, value in zip(table.columns, values):
                table.update_cell(name, col, value)

    @staticmethod
    def _label(name: str, o: dict[str, Any], holding: Any) -> Text:
        colour = str(o.get("color") or "")
        style = {"red": "red", "green": "green", "blue": "blue", "yellow": "yellow", "orange": "dark_orange",
                 "purple": "purple", "cyan": "cyan", "magenta": "magenta", "white": "white", "gray": "grey50",
                 "grey": "grey50", "black": "grey30", "pink": "pink1", "brown": "orange4"}.get(colour, "")
        return Text(("✋ " if holding == name else "") + name, style=style)
