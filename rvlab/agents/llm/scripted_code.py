"""How the scripted stand-in writes skill code: the snippets, the composer and the helpers every plan uses.

Separate from the plans (rvlab.agents.llm.scripted_plans, one per ladder task) because this is the part they
share: Python literals at millimetre precision (`py`), the helper functions a skill may carry (`PRIMITIVE_PLACE`,
`NEAR`, `LINE_POINT`), the `Composer` that calls only the skills the prompt lists (the seed
`pick_and_place_cube`, a learned `arrange_cubes_in_line`) and falls back to primitive code, the reading of
targets out of a task's checks, and `skill_module`, which assembles the answer's module from a `Plan`.
"""

from __future__ import annotations

import json
import string
from typing import Any, Callable, Mapping, Sequence

from rvlab.agents.proposal import TaskProposal

Obs = Mapping[str, Any]


def py(value: Any) -> str:
    """A Python literal for generated code: floats at millimetre precision, strings in double quotes."""
    if value is None or isinstance(value, bool):
        return repr(value)
    if isinstance(value, float):
        text = f"{value:.3f}".rstrip("0").rstrip(".")
        return "0.0" if text in ("-0", "0") else (text if "." in text else text + ".0")
    if isinstance(value, int):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(py(v) for v in value) + "]"
    raise TypeError(type(value))


PRIMITIVE_PLACE = '''
def place_cube(robot, cube, xy, z=None):
    """Pick `cube` and set it down with its centre at (xy, z); z None = resting on the table."""
    h = robot.get_observation()["objects"][cube]["size"][2]
    if z is None:
        z = h / 2
    p = robot.get_object_position(cube)
    safe = z + h + 0.1
    if p[2] + h + 0.1 > safe:
        safe = p[2] + h + 0.1
    robot.open_gripper()
    robot.move_ee([p[0], p[1], safe])
    robot.move_ee([p[0], p[1], p[2]])
    if not robot.close_gripper():
        robot.log(f"could not grasp {cube}")
        return False
    robot.move_ee([p[0], p[1], safe])
    robot.move_ee([xy[0], xy[1], safe])
    robot.move_ee([xy[0], xy[1], z])
    robot.open_gripper()
    robot.move_ee([xy[0], xy[1], safe])
    return True
'''

NEAR = '''
def near(robot, cube, xy, tol=0.01):
    p = robot.get_object_position(cube)
    error = math.hypot(p[0] - xy[0], p[1] - xy[1])
    robot.log(f"{cube} at [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}], {error:.4f} m from [{xy[0]:.3f}, {xy[1]:.3f}]")
    return error <= tol
'''

LINE_POINT = '''
def line_point(start, offset, axis):
    if axis == "x":
        return [start[0] + offset, start[1]]
    return [start[0], start[1] + offset]
'''


class Composer:
    """Writes skill code against the skills the prompt lists (never ones it does not)."""

    def __init__(self, listed: Mapping[str, str]) -> None:
        self.listed = listed
        self.helpers: list[str] = []
        self.seed = "pick_and_place_cube" in listed and all(k in listed["pick_and_place_cube"]
                                                          for k in ("cube_name", "target_xy"))

    def has(self, skill: str, *params: str) -> bool:
        return skill in self.listed and all(p in self.listed[skill] for p in params)

    def helper(self, code: str) -> None:
        if code not in self.helpers:
            self.helpers.append(code)

    def place(self, cube: str, xy: str, z: str = "None") -> str:
        if self.seed:
            return f'skills.call("pick_and_place_cube", cube_name={cube}, target_xy={xy}, target_z={z})'
        self.helper(PRIMITIVE_PLACE)
        return f"place_cube(robot, {cube}, {xy}, {z})"


def skill_module(name: str, description: str, tags: list[str], params: Mapping[str, Any], body: str,
                 composer: Composer) -> str:
    """The skill's module: SKILL_METADATA, the helpers the composer collected, run() with `params` as defaults."""
    signature = ", ".join(["robot"] + [f"{k}={py(v)}" for k, v in params.items()])
    meta = json.dumps({"name": name, "description": description, "tags": tags})
    helpers = "".join(composer.helpers)
    return f"import math\n\nSKILL_METADATA = {meta}\n{helpers}\n\ndef run({signature}):\n{body}"


def fill(template: str, **values: str) -> str:
    """A code template with its `$name` holes filled."""
    return string.Template(template).substitute(values)


def targets(task: TaskProposal) -> dict[str, list[float]]:
    """Each object's target xy from the task's near_xy and at checks (the first one per object)."""
    out: dict[str, list[float]] = {}
    for c in task.checks:
        if c.get("check") == "near_xy":
            out.setdefault(c["obj"], [float(v) for v in c["xy"]])
        elif c.get("check") == "at":
            out.setdefault(c["obj"], [float(v) for v in c["xyz"][:2]])
    return out


def first(task: TaskProposal, kind: str) -> dict[str, Any] | None:
    """The task's first check of that kind, or None."""
    return next((c for c in task.checks if c.get("check") == kind), None)


def axis_and_spacing(points: Sequence[Sequence[float]]) -> tuple[str, float]:
    """The axis a row of points runs along and its signed spacing, from its first two points."""
    dx, dy = points[1][0] - points[0][0], points[1][1] - points[0][1]
    return ("x", round(dx, 4)) if abs(dx) >= abs(dy) else ("y", round(dy, 4))


Plan = tuple[str, str, list[str], dict[str, Any], str]
"""A planned skill: name, description, tags, run()'s keyword defaults, run()'s body."""
PlanFn = Callable[[TaskProposal, Obs, Composer], Plan]


def line_loop(comp: Composer, names: str, start: str, spacing: str, axis: str, indent: str = "    ") -> str:
    """Code placing the cubes `names` in a row: one call of a listed arrange_cubes_in_line, else a loop."""
    comp.helper(LINE_POINT)
    comp.helper(NEAR)
    if comp.has("arrange_cubes_in_line", "cube_names", "start_xy", "spacing", "axis"):
        return (f'{indent}if not skills.call("arrange_cubes_in_line", cube_names={names}, start_xy={start}, '
                f"spacing={spacing}, axis={axis}):\n{indent}    return False\n")
    place = comp.place(f"{names}[i]", "xy")
    return (f"{indent}for i in range(len({names})):\n"
            f"{indent}    xy = line_point({start}, {spacing} * i, {axis})\n"
            f"{indent}    if not {place}:\n"
            f'{indent}        robot.log(f"placing {{{names}[i]}} failed")\n'
            f"{indent}        return False\n")
