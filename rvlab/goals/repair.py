"""Mend the check mistakes a small model repeats after being told, where the intent is not in doubt.

Measured with qwen2.5-coder:1.5b turning typed requests into checks: after three asks with the problem
named, it still wrote `on_table` for every cube of a tower next to the `stack` check, `at` with z 0 (the
table top) for cubes that rest on the table, and (rvlab bench words --no-rules: generated phrasings such as
"... leave the blue cube and the white cylinder alone") `unchanged` with the objects to keep as its `except`.
Each has one reading:
- `on_table` for an object that another check of the same task puts on an object, into the box or up in the
  gripper is boilerplate: the other check says where it rests, so the `on_table` is dropped;
- `at` with a centre z at the table top (|z| <= 5 mm, below any object's resting centre) means "on the table
  at x, y": it becomes `near_xy` + `on_table` with the same tolerance.
- `unchanged(except=K)` where the task moves none of K but moves something: read literally it keeps every
  moved object in place (no final state meets that), so it means `unchanged(objs=K)`.
Only LLM replies are mended (`curriculum.parse_proposal`); checks a person gives are validated as written and
refused with the problem named. Each mend is kept with the proposal (`TaskProposal.repairs`), so it is shown.
Each reads the validated, typed check (rvlab.goals.check.Check), never a raw field: the point of a check is its
predicate's `named_point`, the guard is `Check.rests_on_table`. A check that does not validate is kept as
written, unmended (its intent is in doubt; validation names its problem), and every check is returned as
written, so what a model wrote reaches the prompt and the recording unchanged.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from rvlab.goals.args import DEFAULT_TOL
from rvlab.goals.check import Check, parse_check
from rvlab.goals.predicates import rest_places

TABLE_TOP_Z = 0.005


def _at_table_top(check: Check | None) -> tuple[str, tuple[float, ...]] | None:
    """(object, (x, y, z)) of a check that puts one object's centre at a point whose height is the table top,
    else None: below any object's resting centre, so the point can only mean "resting on the table at x, y"."""
    point = check.named_point if check is not None else None
    moved = check.moved_objects if check is not None else []
    if point is None or len(point) != 3 or abs(point[2]) > TABLE_TOP_Z or len(moved) != 1:
        return None
    return moved[0], point


def _kept_as_except(check: Check | None, moved: set[str]) -> list[str] | None:
    """The objects of an `unchanged` that names them in `except` though the task moves none of them (and
    moves something): read literally, every object the task moves must stay put, which no final state meets,
    so the one reading left is "these stay"; None for any other check."""
    if check is None or check.name != "unchanged" or check.get("objs") or not moved:
        return None
    kept = [str(o) for o in check.get("except") or []]
    return kept if kept and not set(kept) & moved else None


def repair_checks(checks: Sequence[Mapping[str, Any]]) -> tuple[list[dict[str, Any]], list[str]]:
    """The mended checks and one line per mend (empty when nothing needed mending)."""
    typed = [parse_check(c)[0] for c in checks]  # a Check as it is; None: it does not validate
    on_table = {t.rests_on_table for t in typed if t is not None} - {None}
    moved = {o for t in typed if t is not None for o in t.moved_objects}  # a guard moves nothing
    out: list[dict[str, Any]] = []
    notes: list[str] = []
    elsewhere = rest_places(checks)  # on an object, in the box or up
    for c, t in zip(checks, typed):
        kept = _kept_as_except(t, moved)
        if t is not None and kept is not None:
            out.append({"check": "unchanged", "objs": kept, "tol": t.get("tol", DEFAULT_TOL)})
            notes.append(f"unchanged(except={kept}) of objects the task does not move read as unchanged(objs={kept})")
            continue
        obj = t.rests_on_table if t is not None else None
        if obj is not None and obj in elsewhere:
            notes.append(f"dropped on_table(obj={obj}): another check puts it on an object, in the box or up")
            continue
        table_top = _at_table_top(t)
        if t is not None and table_top is not None:
            obj, (x, y, z) = table_top
            tol = t.get("tol", DEFAULT_TOL)
            out.append({"check": "near_xy", "obj": obj, "xy": [x, y], "tol": tol})
            if obj not in on_table:
                out.append({"check": "on_table", "obj": obj, "tol": tol})
            notes.append(f"{t.name}(obj={obj}) with z {z} (the table top) read as near_xy + on_table")
            continue
        out.append(dict(c))
    return out, notes
