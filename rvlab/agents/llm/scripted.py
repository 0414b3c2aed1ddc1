"""The scripted backend: a deterministic offline stand-in for an LLM (for CI and trying rvlab with no server).

It is not an LLM and never claims to be: `name` is "scripted", every response names it as the model, and
its token counts are estimates (`extra["tokens_estimated"]`). It answers the same rendered prompts through
the same interface with the outputs a model must produce (a JSON task proposal, a fenced Python skill, a
JSON verdict, a JSON reflection), reading the task, scene and skills back out of the prompt text, so prompt
building, parsing, validation, retries and accounting are all exercised for real.

Curriculum: the reference ladder in order of difficulty (pick and place to a free spot, cube in box, stack
two, line of three, pyramid of three, row sorted by colour, L-shape, 2x2 square, staircase), with real
object names, free target positions computed from the scene in the prompt, and machine-checkable checks;
rungs the scene cannot host are skipped, failed rungs are revisited after the untried ones.
Planner: skills that compose `pick_and_place_cube` and reuse skills learned earlier in the run
(`arrange_cubes_in_line`, `stack_cubes`) when the prompt lists them, as a good LLM would.
Critic: evaluates the task's checks on the before/after numbers in its prompt (honestly).
Faults (`settings.llm.scripted_faults`): `miss_first` (each task's first attempt aims 4 cm off target: it
runs, the checks fail, reflection and retry run), `bug_first` (each task's first attempt misspells an object name,
so validation, reflection and retry run), `wrong_verdict` (the critic says success when the numbers say
failure, so disagreement handling runs).
"""

from __future__ import annotations

import json
import re
import string
import time
from typing import Any, Callable, Mapping, Sequence

from rvlab.agents import checks as ck
from rvlab.agents import ladder
from rvlab.agents import prompts
from rvlab.agents.ladder import COLOUR_ORDER, next_rung
from rvlab.agents.proposal import TaskProposal, proposal_data, task_from_text
from rvlab.agents.requests import checks_from_request, user_task_name
from rvlab.agents.llm.base import LLMError, LLMResponse, Message, TokenCallback

Obs = Mapping[str, Any]

FAULTS = ("bug_first", "miss_first", "wrong_verdict")
# --------------------------------------------------------------------------------------------- helpers

def _section(text: str, prefix: str, role: str, required: bool = True) -> str:
    for key, body in prompts.sections(text).items():
        if key.startswith(prefix):
            return body
    if required:
        raise LLMError(f"scripted backend: the {role} prompt has no '## {prefix.capitalize()}...' section; it reads "
                       f"prompts rendered from prompts/{role}.txt, so a custom template must keep its headings")
    return ""


def _py(value: Any) -> str:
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
        return "[" + ", ".join(_py(v) for v in value) + "]"
    raise TypeError(type(value))




def _names_in(section: str) -> list[str]:
    """The task names a `- name: ...` list holds, in order, repeats kept (a task that failed twice)."""
    return [m.group(1) for m in re.finditer(r"^- ([a-z][a-z0-9_]*)", section, re.M)]


def _curriculum_answer(prompt: str) -> str:
    obs = prompts.parse_observation_text(_section(prompt, "scene", "curriculum"))
    completed = _names_in(_section(prompt, "completed", "curriculum", required=False))
    failed = _names_in(_section(prompt, "failed", "curriculum", required=False))
    problems = _section(prompt, "problems", "curriculum", required=False)
    rejected = set(re.findall(r'"name":\s*"([a-z][a-z0-9_]*)"', problems))
    request = _section(prompt, "request", "curriculum", required=False)
    if request:
        text = request.split("\n")[0].strip()
        checks = checks_from_request(text, obs) or []
        name = user_task_name(text, completed)
        return json.dumps(proposal_data(name, text, text, checks, 3))
    proposal = next_rung(obs, completed, failed, rejected)
    if proposal is not None:
        return json.dumps(proposal)
    # The ladder is done and a fixed script invents nothing: it says so in an answer the curriculum refuses,
    # so the run ends the way it does when a model has no valid new task.
    return json.dumps({"name": "", "description": "the scripted stand-in has no task beyond the ladder",
                       "success_criteria": "", "checks": [], "difficulty": 0, "required_skills": []})


# --------------------------------------------------------------------------------------------- planner

_PRIMITIVE_PLACE = '''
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

_NEAR = '''
def near(robot, cube, xy, tol=0.01):
    p = robot.get_object_position(cube)
    error = math.hypot(p[0] - xy[0], p[1] - xy[1])
    robot.log(f"{cube} at [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}], {error:.4f} m from [{xy[0]:.3f}, {xy[1]:.3f}]")
    return error <= tol
'''

_LINE_POINT = '''
def line_point(start, offset, axis):
    if axis == "x":
        return [start[0] + offset, start[1]]
    return [start[0], start[1] + offset]
'''


class _Composer:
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
        self.helper(_PRIMITIVE_PLACE)
        return f"place_cube(robot, {cube}, {xy}, {z})"


def _module(name: str, description: str, tags: list[str], params: Mapping[str, Any], body: str,
            composer: _Composer) -> str:
    signature = ", ".join(["robot"] + [f"{k}={_py(v)}" for k, v in params.items()])
    meta = json.dumps({"name": name, "description": description, "tags": tags})
    helpers = "".join(composer.helpers)
    return f"import math\n\nSKILL_METADATA = {meta}\n{helpers}\n\ndef run({signature}):\n{body}"


def _body(template: str, **values: str) -> str:
    return string.Template(template).substitute(values)


def _targets(task: TaskProposal) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for c in task.checks:
        if c.get("check") == "near_xy":
            out.setdefault(c["obj"], [float(v) for v in c["xy"]])
        elif c.get("check") == "at":
            out.setdefault(c["obj"], [float(v) for v in c["xyz"][:2]])
    return out


def _first(task: TaskProposal, kind: str) -> dict[str, Any] | None:
    return next((c for c in task.checks if c.get("check") == kind), None)


def _axis_and_spacing(points: Sequence[Sequence[float]]) -> tuple[str, float]:
    dx, dy = points[1][0] - points[0][0], points[1][1] - points[0][1]
    return ("x", round(dx, 4)) if abs(dx) >= abs(dy) else ("y", round(dy, 4))


Plan = tuple[str, str, list[str], dict[str, Any], str]
"""A planned skill: name, description, tags, run()'s keyword defaults, run()'s body."""
PlanFn = Callable[[TaskProposal, Obs, _Composer], Plan]

PLANS: dict[str, PlanFn] = {}
"""The plan for each ladder task, by task name (registered with `plans`); any other task: `_plan_generic`."""


def plans(task: ladder.LadderTask) -> Callable[[PlanFn], PlanFn]:
    """Register the decorated function as the stand-in's plan for that ladder task."""
    def register(plan: PlanFn) -> PlanFn:
        if task.name in PLANS:
            raise ValueError(f"ladder task {task.name!r} has two scripted plans")
        PLANS[task.name] = plan
        return plan
    return register


@plans(ladder.place_cube_at_spot)
def _plan_place(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    cube, xy = next(iter(_targets(task).items()))
    comp.helper(_NEAR)
    body = _body('''    if not $place:
        robot.log(f"placing {cube_name} failed")
        return False
    return near(robot, cube_name, target_xy)
''', place=comp.place("cube_name", "target_xy"))
    return ("place_cube_at", "Pick up a cube and set it down on the table at a given xy position, then verify it.",
            ["pick", "place", "cube"], {"cube_name": cube, "target_xy": xy}, body)


@plans(ladder.put_cube_in_box)
def _plan_box(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    check = _first(task, "in_box")
    assert check is not None
    body = _body('''    observation = robot.get_observation()
    box = observation["box"]
    if box is None:
        robot.log("this scene has no box")
        return False
    floor = box["position"]
    h = observation["objects"][cube_name]["size"][2]
    if not $place:
        robot.log(f"placing {cube_name} in the box failed")
        return False
    p = robot.get_object_position(cube_name)
    inside = abs(p[0] - floor[0]) < box["size"][0] / 2 and abs(p[1] - floor[1]) < box["size"][1] / 2
    robot.log(f"{cube_name} at [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}], box floor centre {floor}")
    return inside and p[2] < floor[2] + box["size"][2]
''', place=comp.place("cube_name", "[floor[0], floor[1]]", "floor[2] + h / 2"))
    return ("put_cube_in_box", "Pick up a cube and put it down on the floor of the open box, centred.",
            ["box", "place", "cube"], {"cube_name": check["obj"]}, body)


@plans(ladder.stack_two_cubes)
def _plan_stack(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    check = _first(task, "on_top")
    assert check is not None
    bottom = check["b"][0] if isinstance(check["b"], list) else check["b"]
    body = _body('''    objects = robot.get_observation()["objects"]
    bottom = robot.get_object_position(bottom_cube)
    z = bottom[2] + (objects[bottom_cube]["size"][2] + objects[top_cube]["size"][2]) / 2
    if not $place:
        robot.log(f"placing {top_cube} failed")
        return False
    top = robot.get_object_position(top_cube)
    error = math.hypot(top[0] - bottom[0], top[1] - bottom[1])
    robot.log(f"{top_cube} at [{top[0]:.3f}, {top[1]:.3f}, {top[2]:.3f}], xy error {error:.4f} m")
    return error < 0.01 and abs(top[2] - z) < 0.01
''', place=comp.place("top_cube", "[bottom[0], bottom[1]]", "z"))
    return ("stack_cubes", "Pick up one cube and set it centred on top of another cube.", ["stack", "cube"],
            {"top_cube": check["a"], "bottom_cube": bottom}, body)


def _line_loop(comp: _Composer, names: str, start: str, spacing: str, axis: str, indent: str = "    ") -> str:
    comp.helper(_LINE_POINT)
    comp.helper(_NEAR)
    if comp.has("arrange_cubes_in_line", "cube_names", "start_xy", "spacing", "axis"):
        return (f'{indent}if not skills.call("arrange_cubes_in_line", cube_names={names}, start_xy={start}, '
                f"spacing={spacing}, axis={axis}):\n{indent}    return False\n")
    place = comp.place(f"{names}[i]", "xy")
    return (f"{indent}for i in range(len({names})):\n"
            f"{indent}    xy = line_point({start}, {spacing} * i, {axis})\n"
            f"{indent}    if not {place}:\n"
            f'{indent}        robot.log(f"placing {{{names}[i]}} failed")\n'
            f"{indent}        return False\n")


_VERIFY_LINE = '''    ok = True
    for i in range(len(cube_names)):
        if not near(robot, cube_names[i], line_point(start_xy, spacing * i, axis)):
            ok = False
    return ok
'''


@plans(ladder.line_of_three_cubes)
def _plan_line(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    targets = _targets(task)
    names = list(targets)
    axis, spacing = _axis_and_spacing([targets[n] for n in names])
    comp.listed = {k: v for k, v in comp.listed.items() if k != "arrange_cubes_in_line"}  # this skill is that one
    body = _line_loop(comp, "cube_names", "start_xy", "spacing", "axis") + _VERIFY_LINE
    return ("arrange_cubes_in_line", "Place cubes in a straight row along the x or y axis, evenly spaced, "
            "starting at a given xy position.", ["line", "row", "arrange", "cube"],
            {"cube_names": names, "start_xy": targets[names[0]], "spacing": spacing, "axis": axis}, body)


@plans(ladder.pyramid_of_three_cubes)
def _plan_pyramid(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    top_check = _first(task, "on_top")
    assert top_check is not None
    bases = list(top_check["b"]) if isinstance(top_check["b"], list) else [top_check["b"]]
    targets = _targets(task)
    axis, spacing = _axis_and_spacing([targets[b] for b in bases])
    body = _line_loop(comp, "base_cubes", "start_xy", "spacing", "axis") + _body('''    objects = robot.get_observation()["objects"]
    a = robot.get_object_position(base_cubes[0])
    b = robot.get_object_position(base_cubes[1])
    base_top = a[2]
    if b[2] > base_top:
        base_top = b[2]
    z = base_top + (objects[base_cubes[0]]["size"][2] + objects[top_cube]["size"][2]) / 2
    centre = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]
    if not $place:
        robot.log(f"placing {top_cube} failed")
        return False
    top = robot.get_object_position(top_cube)
    error = math.hypot(top[0] - centre[0], top[1] - centre[1])
    robot.log(f"{top_cube} at [{top[0]:.3f}, {top[1]:.3f}, {top[2]:.3f}], {error:.4f} m from the centre")
    return error < 0.01 and abs(top[2] - z) < 0.01
''', place=comp.place("top_cube", "centre", "z"))
    return ("build_pyramid", "Build a three-cube pyramid: two base cubes side by side, a third resting across both.",
            ["pyramid", "stack", "cube"],
            {"base_cubes": bases, "top_cube": top_check["a"], "start_xy": targets[bases[0]], "spacing": spacing,
             "axis": axis}, body)


@plans(ladder.sort_cubes_by_colour)
def _plan_sort(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    targets = _targets(task)
    order_check = _first(task, "order")
    ordered = list(order_check["objs"]) if order_check else list(targets)
    axis, spacing = _axis_and_spacing([targets[n] for n in ordered])
    names = [n for n in (obs.get("objects") or {}) if n in ordered]  # scene order: the skill does the sorting
    body = _body('''    objects = robot.get_observation()["objects"]
    ordered = []
    for colour in colour_order:
        for name in cube_names:
            if objects[name]["color"] == colour and name not in ordered:
                ordered.append(name)
    for name in cube_names:
        if name not in ordered:
            ordered.append(name)
    robot.log(f"colour order: {ordered}")
''') + _line_loop(comp, "ordered", "start_xy", "spacing", "axis") + '''    ok = True
    for i in range(len(ordered)):
        if not near(robot, ordered[i], line_point(start_xy, spacing * i, axis)):
            ok = False
    return ok
'''
    return ("sort_cubes_by_colour", "Sort cubes by colour into an evenly spaced row (red, orange, yellow, green, blue, "
            "purple, ...).", ["sort", "colour", "row", "cube"],
            {"cube_names": names, "start_xy": targets[ordered[0]], "spacing": spacing, "axis": axis,
             "colour_order": COLOUR_ORDER}, body)


@plans(ladder.l_shape_of_three_cubes)
def _plan_l_shape(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    targets = _targets(task)
    names = list(targets)
    corner = targets[names[0]]
    arms = sorted(names[1:], key=lambda n: -abs(targets[n][0] - corner[0]))  # x arm first
    spacing = round(abs(targets[arms[0]][0] - corner[0]), 4)
    spacing_y = round(abs(targets[arms[1]][1] - corner[1]), 4)
    names = [names[0]] + arms
    body = _body('''    first = [cube_names[0], cube_names[1]]
''') + _line_loop(comp, "first", "corner_xy", "spacing", '"x"') + _body('''    third = [corner_xy[0], corner_xy[1] + spacing_y]
    if not $place:
        robot.log(f"placing {cube_names[2]} failed")
        return False
    ok = near(robot, cube_names[0], corner_xy)
    ok = near(robot, cube_names[1], [corner_xy[0] + spacing, corner_xy[1]]) and ok
    return near(robot, cube_names[2], third) and ok
''', place=comp.place("cube_names[2]", "third"))
    return ("build_l_shape", "Place three cubes in an L-shape: a corner cube, one along +x and one along +y.",
            ["shape", "l-shape", "cube"],
            {"cube_names": names, "corner_xy": corner, "spacing": spacing, "spacing_y": spacing_y}, body)


@plans(ladder.square_of_four_cubes)
def _plan_square(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    targets = _targets(task)
    names = sorted(targets, key=lambda n: (round(targets[n][1], 3), targets[n][0]))  # row by row
    corner = targets[names[0]]
    spacing = round(abs(targets[names[1]][0] - corner[0]), 4)
    spacing_y = round(abs(targets[names[2]][1] - corner[1]), 4)
    body = (_body('''    rows = [[cube_names[0], cube_names[1]], [cube_names[2], cube_names[3]]]
    row0 = rows[0]
    row1 = rows[1]
    second = [corner_xy[0], corner_xy[1] + spacing_y]
''') + _line_loop(comp, "row0", "corner_xy", "spacing", '"x"') + _line_loop(comp, "row1", "second", "spacing", '"x"')
            + '''    ok = True
    for r in range(2):
        for i in range(2):
            if not near(robot, rows[r][i], [corner_xy[0] + spacing * i, corner_xy[1] + spacing_y * r]):
                ok = False
    return ok
''')
    return ("build_square", "Place four cubes in a 2x2 square grid on the table, rows along x.", ["square", "shape", "cube"],
            {"cube_names": names, "corner_xy": corner, "spacing": spacing, "spacing_y": spacing_y}, body)


@plans(ladder.staircase_of_cubes)
def _plan_staircase(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    targets = _targets(task)
    columns: list[list[str]] = []
    for c in task.checks:
        if c.get("check") == "stack":
            columns.append(list(c["objs"]))
        elif c.get("check") == "on_table" and c["obj"] in targets:
            columns.append([c["obj"]])
    columns.sort(key=len)
    bases = [col[0] for col in columns]
    axis, spacing = _axis_and_spacing([targets[b] for b in bases])
    flat = [n for col in columns for n in col]
    comp.helper(_LINE_POINT)
    comp.helper(_NEAR)
    if comp.has("stack_cubes", "top_cube", "bottom_cube"):
        put_on = '''            if not skills.call("stack_cubes", top_cube=cube_names[k], bottom_cube=below):
                return False
'''
    else:
        put_on = _body('''            objects = robot.get_observation()["objects"]
            p = robot.get_object_position(below)
            z = p[2] + (objects[below]["size"][2] + objects[cube_names[k]]["size"][2]) / 2
            if not $place:
                return False
''', place=comp.place("cube_names[k]", "[p[0], p[1]]", "z"))
    body = _body('''    k = 0
    column = 0
    while k < len(cube_names):
        xy = line_point(start_xy, spacing * column, axis)
        if not $place:
            robot.log(f"placing {cube_names[k]} failed")
            return False
        below = cube_names[k]
        k = k + 1
        for level in range(column):
            if k >= len(cube_names):
                break
$put_on            below = cube_names[k]
            k = k + 1
        column = column + 1
    ok = True
    k = 0
    column = 0
    while k < len(cube_names):
        if not near(robot, cube_names[k], line_point(start_xy, spacing * column, axis)):
            ok = False
        k = k + column + 1
        column = column + 1
    return ok
''', place=comp.place("cube_names[k]", "xy"), put_on=put_on)
    return ("build_staircase", "Build a staircase of cube columns with heights 1, 2, 3, ... in a row, bottom cubes "
            "first.", ["staircase", "stack", "cube"],
            {"cube_names": flat, "start_xy": targets[bases[0]], "spacing": spacing, "axis": axis}, body)


def _plan_generic(task: TaskProposal, obs: Obs, comp: _Composer) -> Plan:
    """Any other task: derive placements (object, xy, z) from its checks, supports first."""
    objects = obs.get("objects") or {}
    targets = _targets(task)
    placements: dict[str, list[Any]] = {}
    box = obs.get("box")
    boxed = [c["obj"] for c in task.checks if c.get("check") == "in_box"]
    for i, name in enumerate(boxed):
        if box and name in objects:
            dx = (i - (len(boxed) - 1) / 2) * (objects[name]["size"][0] + 0.005)
            placements[name] = [name, [round(box["position"][0] + dx, 4), box["position"][1]],
                                round(box["position"][2] + objects[name]["size"][2] / 2, 4)]
    for name, xy in targets.items():
        placements.setdefault(name, [name, xy, None])

    def where(name: str) -> tuple[list[float], float]:
        if name in placements:
            p = placements[name]
            z = p[2] if p[2] is not None else objects[name]["size"][2] / 2
            return p[1], z
        return objects[name]["position"][:2], objects[name]["position"][2]

    for c in task.checks:
        if c.get("check") == "on_top":
            bases = c["b"] if isinstance(c["b"], list) else [c["b"]]
            spots = [where(b) for b in bases]
            xy = targets.get(c["a"]) or [round(sum(s[0][0] for s in spots) / len(spots), 4),
                                         round(sum(s[0][1] for s in spots) / len(spots), 4)]
            z = max(s[1] for s in spots) + (objects[bases[0]]["size"][2] + objects[c["a"]]["size"][2]) / 2
            placements[c["a"]] = [c["a"], xy, round(z, 4)]
        elif c.get("check") == "stack":
            for below, above in zip(c["objs"], c["objs"][1:]):
                (bxy, bz) = where(below)
                placements[above] = [above, bxy, round(bz + (objects[below]["size"][2] + objects[above]["size"][2]) / 2, 4)]
    ordered = sorted(placements.values(), key=lambda p: (p[2] or 0.0))
    comp.helper(_NEAR)
    body = _body('''    for item in placements:
        if not $place:
            robot.log(f"placing {item[0]} failed")
            return False
    ok = True
    for item in placements:
        if not near(robot, item[0], item[1]):
            ok = False
    return ok
''', place=comp.place("item[0]", "item[1]", "item[2]"))
    return ("place_objects_at_targets", "Place objects one by one at target xy positions and heights (None = on the "
            "table), in the listed order.", ["place", "arrange"], {"placements": ordered}, body)




def _misspell(name: str) -> str:
    return name[:-2] + name[-1] + name[-2] if len(name) > 2 and name[-1] != name[-2] else name + "x"


def _inject_bug(params: dict[str, Any], obs: Obs) -> dict[str, Any]:
    """Misspell the first object name among the defaults (what a small model does)."""
    objects = set(obs.get("objects") or {})
    out = dict(params)
    for key, value in out.items():
        if isinstance(value, str) and value in objects:
            out[key] = _misspell(value)
            return out
        if isinstance(value, list):
            for i, item in enumerate(value):
                if isinstance(item, str) and item in objects:
                    out[key] = value[:i] + [_misspell(item)] + value[i + 1:]
                    return out
                if isinstance(item, list) and item and isinstance(item[0], str) and item[0] in objects:
                    out[key] = value[:i] + [[_misspell(item[0])] + item[1:]] + value[i + 1:]
                    return out
    return out


def _shift_first_xy(value: Any, dx: float) -> tuple[Any, bool]:
    """Copy of `value` with the first [x, y] pair found moved by dx in x (depth-first)."""
    if isinstance(value, list):
        if len(value) in (2, 3) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return [round(value[0] + dx, 4), *value[1:]], True
        out = list(value)
        for i, item in enumerate(out):
            shifted, done = _shift_first_xy(item, dx)
            if done:
                out[i] = shifted
                return out, True
    return value, False


def _inject_miss(params: dict[str, Any]) -> dict[str, Any]:
    """Move the first target 4 cm off in x: code that runs fine but misses (checks fail, reflection runs)."""
    out = dict(params)
    for key, value in out.items():
        shifted, done = _shift_first_xy(value, 0.04)
        if done:
            out[key] = shifted
            return out
    return out


def _planner_answer(prompt: str, faults: set[str]) -> str:
    task = task_from_text(_section(prompt, "task", "planner"))
    if task is None:
        raise LLMError("scripted backend: the planner prompt's '## Task' section has no 'Task: NAME (difficulty N)' line")
    obs = prompts.parse_observation_text(_section(prompt, "scene", "planner"))
    listed = dict(prompts.parse_skills_text(_section(prompt, "skills", "planner", required=False)))
    first_attempt = not _section(prompt, "previous attempts", "planner", required=False)
    comp = _Composer(listed)
    plan = PLANS.get(task.name, _plan_generic)
    try:
        name, description, tags, params, body = plan(task, obs, comp)
    except (KeyError, IndexError, StopIteration, AssertionError, TypeError):
        comp = _Composer(listed)
        name, description, tags, params, body = _plan_generic(task, obs, comp)
    if "bug_first" in faults and first_attempt:
        params = _inject_bug(params, obs)
    if "miss_first" in faults and first_attempt:
        params = _inject_miss(params)
    code = _module(name, description, tags, params, body, comp)
    return f"Skill `{name}` for task {task.name}:\n\n```python\n{code}```\n"


# ---------------------------------------------------------------------------------------------- critic

def _critic_answer(prompt: str, faults: set[str]) -> str:
    task = task_from_text(_section(prompt, "task", "critic"))
    pre = prompts.parse_observation_text(_section(prompt, "before", "critic"))
    post = prompts.parse_observation_text(_section(prompt, "after", "critic"))
    execution = _section(prompt, "execution", "critic", required=False)
    returned_true = bool(re.search(r"returned: True\b", execution))
    errored = "error:" in execution
    if task is not None and task.checks:
        results = ck.evaluate_all(task.checks, pre, post)
        failed = [r for r in results if not r.passed]
        success = not failed
        if failed:
            reasoning = f"{len(failed)} of {len(results)} conditions fail on the After positions: {failed[0].detail}"
        else:
            reasoning = "All conditions hold on the After positions: " + "; ".join(r.detail for r in results[:2])
        close = [r for r in results if isinstance(r.measured.get("error"), float) and r.measured.get("tol")
                 and r.measured["error"] > 0.7 * r.measured["tol"]]
        confidence = 0.9 if not close else 0.7
    else:
        changes = _section(prompt, "changes", "critic", required=False)
        moved = "moved" in changes
        success = returned_true and not errored and moved
        reasoning = (f"No checks given; the skill returned {'True' if returned_true else 'not True'}, "
                     f"{'raised an error' if errored else 'raised no error'}, and "
                     f"{'objects moved: ' + prompts.one_line(changes, 200) if moved else 'nothing moved'}.")
        confidence = 0.6
    if "wrong_verdict" in faults and not success:
        success, confidence = True, 0.8
        reasoning = "The skill ran and the cubes look about right. (scripted fault: wrong_verdict)"
    return json.dumps({"success": success, "reasoning": reasoning, "confidence": confidence})


# ------------------------------------------------------------------------------------------ reflection

def _reflection_answer(prompt: str) -> str:
    happened = _section(prompt, "what happened", "reflection", required=False)
    failed = _section(prompt, "failed checks", "reflection", required=False)
    fixes: list[str] = []
    if "rejected before running" in happened:
        problems = [line[2:] for line in happened.splitlines() if line.startswith("- ")]
        first = problems[0] if problems else happened
        analysis = f"The code never ran: validation found {len(problems)} problem(s), first: {first}"
        root = first
        for p in problems:
            m = re.search(r"unknown object '([^']+)'; objects are (.+)$", p)
            if m:
                fixes.append(f"replace '{m.group(1)}' with the exact scene name (one of: {m.group(2)})")
            elif "unknown skill" in p:
                fixes.append("call only the skills listed under 'Skills you can call'")
            elif "has no keyword" in p:
                fixes.append("use the keyword names shown in the skill's signature")
            elif "syntax error" in p:
                fixes.append(f"fix the syntax: {p}")
            else:
                fixes.append(f"fix: {p}")
    elif "error:" in happened:
        error = re.search(r"error: (.*)", happened)
        text = error.group(1) if error else happened
        analysis = f"The skill raised an error while running: {text}"
        root = text
        fixes = [f"fix the line named in the error ({text})",
                 "use only the robot API methods and the object names from the prompt"]
    elif failed and failed not in ("(none)", "(not evaluated)"):
        first = failed.splitlines()[0].removeprefix("FAIL ").strip()
        analysis = f"The skill ran but the final state misses the task: {first}"
        root = f"a placement did not reach its target: {first}"
        fixes = ["pass the exact target coordinates from the task's checks to pick_and_place_cube",
                 "compute target_z from the supporting object's measured centre z plus half of both heights",
                 "check positions with robot.get_object_position before returning True"]
    else:
        analysis = "The skill returned without achieving the task and without an error."
        root = "run returned False or None"
        fixes = ["make every step's result decide the return value", "log measured positions to see which step failed"]
    return json.dumps({"analysis": analysis, "root_cause": root, "suggested_fixes": fixes[:4]})


# ----------------------------------------------------------------------------------------------- class

class ScriptedBackend:
    """Implements `LLMBackend`; see the module docstring. `settings` may be None (no faults)."""

    name = "scripted"

    def __init__(self, settings: Any = None) -> None:
        raw = ""
        if settings is not None:
            llm = getattr(settings, "llm", settings)
            raw = getattr(llm, "scripted_faults", "") or ""
        self.faults = {f.strip() for f in raw.split(",") if f.strip()}
        unknown = self.faults - set(FAULTS)
        if unknown:
            raise LLMError(f"scripted backend: unknown fault(s) {', '.join(sorted(unknown))}; faults are "
                           f"{', '.join(FAULTS)}", fix="set llm.scripted_faults to a comma list of those")

    def describe(self) -> str:
        faults = f"; faults: {', '.join(sorted(self.faults))}" if self.faults else ""
        return f"scripted (deterministic offline stand-in, not an LLM; token counts estimated{faults})"

    def complete(self, role: str, messages: list[Message], *, temperature: float = 0.0, max_tokens: int = 0,
                 model: str = "", json_schema: dict[str, Any] | None = None,
                 on_token: TokenCallback | None = None) -> LLMResponse:
        start = time.perf_counter()
        prompt = "\n\n".join(m.content for m in messages)
        if role == "curriculum":
            text = _curriculum_answer(prompt)
        elif role == "planner":
            text = _planner_answer(prompt, self.faults)
        elif role == "critic":
            text = _critic_answer(prompt, self.faults)
        elif role == "reflection":
            text = _reflection_answer(prompt)
        else:
            raise LLMError(f"scripted backend: unknown role {role!r}; roles are curriculum, planner, critic, reflection")
        if on_token is not None:
            for line in text.splitlines(keepends=True):
                on_token(line)
        return LLMResponse(text=text, prompt_tokens=prompts.count_tokens(prompt),
                           completion_tokens=prompts.count_tokens(text), latency_s=time.perf_counter() - start,
                           model="scripted", backend=self.name,
                           extra={"tokens_estimated": True, "faults": sorted(self.faults)})
