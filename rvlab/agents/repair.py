"""Mend the two check mistakes a small model repeats after being told, where the intent is not in doubt.

Measured with qwen2.5-coder:1.5b turning typed requests into checks: after three asks with the problem
named, it still wrote `on_table` for every cube of a tower next to the `stack` check, and `at` with z 0 (the
table top) for cubes that rest on the table. Both have one reading:
- `on_table` for an object that another check of the same task puts on an object, into the box or up in the
  gripper is boilerplate: the other check says where it rests, so the `on_table` is dropped;
- `at` with a centre z at the table top (|z| <= 5 mm, below any object's resting centre) means "on the table
  at x, y": it becomes `near_xy` + `on_table` with the same tolerance.
Only LLM replies are mended (`curriculum.parse_proposal`); checks a person gives are validated as written and
refused with the problem named. Each mend is kept with the proposal (`TaskProposal.repairs`), so it is shown.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.goals.geometry import rest_places

TABLE_TOP_Z = 0.005


def repair_checks(checks: Sequence[Mapping[str, Any]]) -> tuple[list[dict[str, Any]], list[str]]:
    """The mended checks and one line per mend (empty when nothing needed mending)."""
    out: list[dict[str, Any]] = []
    notes: list[str] = []
    elsewhere = rest_places(checks)  # on an object, in the box or up
    for c in checks:
        kind = c.get("check")
        if kind == "on_table" and str(c.get("obj")) in elsewhere:
            notes.append(f"dropped on_table(obj={c.get('obj')}): another check puts it on an object, in the box or up")
            continue
        xyz = c.get("xyz")
        if (kind == "at" and isinstance(xyz, (list, tuple)) and len(xyz) == 3 and isinstance(xyz[2], (int, float))
                and abs(float(xyz[2])) <= TABLE_TOP_Z):
            tol = c.get("tol", ck.DEFAULT_TOL)
            out.append({"check": "near_xy", "obj": c.get("obj"), "xy": [xyz[0], xyz[1]], "tol": tol})
            if not any(o.get("check") == "on_table" and o.get("obj") == c.get("obj") for o in checks):
                out.append({"check": "on_table", "obj": c.get("obj"), "tol": tol})
            notes.append(f"at(obj={c.get('obj')}) with z {xyz[2]} (the table top) read as near_xy + on_table")
            continue
        out.append(dict(c))
    return out, notes
