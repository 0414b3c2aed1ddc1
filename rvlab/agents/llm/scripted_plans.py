"""The scripted stand-in's skill plans: one registered against each ladder task, and one for any other task.

Separate from the code toolkit (rvlab.agents.llm.scripted_code) and from the answering of prompts
(rvlab.agents.llm.scripted_answers) because these are the per-task knowledge: what a good model would write for
each rung (place, box, stack, line, pyramid, sort, L-shape, square, staircase), reusing the skills learned
earlier in the run when the prompt lists them. A plan returns a `Plan` (name, description, tags, run()'s keyword
defaults, run()'s body); `plans(task)` registers one in `PLANS` against a `ladder.LadderTask`, and
`plan_generic` derives placements from the checks of any task without a plan of its own.
"""

from __future__ import annotations

from typing import Any, Callable

from rvlab.agents import ladder
from rvlab.agents.ladder import COLOUR_ORDER
from rvlab.agents.llm import scripted_code as sc
from rvlab.agents.llm.scripted_code import Composer, Obs, Plan, PlanFn
from rvlab.agents.proposal import TaskProposal

PLANS: dict[str, PlanFn] = {}
"""The plan for each ladder task, by task name (registered with `plans`); any other task: `plan_generic`."""


def plans(task: ladder.LadderTask) -> Callable[[PlanFn], PlanFn]:
    """Register the decorated function as the stand-in's plan for that ladder task."""
    def register(plan: PlanFn) -> PlanFn:
        if task.name in PLANS:
            raise ValueError(f"ladder task {task.name!r} has two scripted plans")
        PLANS[task.name] = plan
        return plan
    return register


@plans(ladder.place_cube_at_spot)
def _plan_place(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    cube, xy = next(iter(sc.targets(task).items()))
    comp.helper(sc.NEAR)
    body = sc.fill('''    if not $place:
        robot.log(f"placing {cube_name} failed")
        return False
    return near(robot, cube_name, target_xy)
''', place=comp.place("cube_name", "target_xy"))
    return ("place_cube_at", "Pick up a cube and set it down on the table at a given xy position, then verify it.",
            ["pick", "place", "cube"], {"cube_name": cube, "target_xy": xy}, body)


@plans(ladder.put_cube_in_box)
def _plan_box(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    check = sc.first(task, "in_box")
    assert check is not None
    body = sc.fill('''    observation = robot.get_observation()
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
def _plan_stack(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    check = sc.first(task, "on_top")
    assert check is not None
    bottom = check["b"][0] if isinstance(check["b"], list) else check["b"]
    body = sc.fill('''    objects = robot.get_observation()["objects"]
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


_VERIFY_LINE = '''    ok = True
    for i in range(len(cube_names)):
        if not near(robot, cube_names[i], line_point(start_xy, spacing * i, axis)):
            ok = False
    return ok
'''


@plans(ladder.line_of_three_cubes)
def _plan_line(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    targets = sc.targets(task)
    names = list(targets)
    axis, spacing = sc.axis_and_spacing([targets[n] for n in names])
    comp.listed = {k: v for k, v in comp.listed.items() if k != "arrange_cubes_in_line"}  # this skill is that one
    body = sc.line_loop(comp, "cube_names", "start_xy", "spacing", "axis") + _VERIFY_LINE
    return ("arrange_cubes_in_line", "Place cubes in a straight row along the x or y axis, evenly spaced, "
            "starting at a given xy position.", ["line", "row", "arrange", "cube"],
            {"cube_names": names, "start_xy": targets[names[0]], "spacing": spacing, "axis": axis}, body)


@plans(ladder.pyramid_of_three_cubes)
def _plan_pyramid(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    top_check = sc.first(task, "on_top")
    assert top_check is not None
    bases = list(top_check["b"]) if isinstance(top_check["b"], list) else [top_check["b"]]
    targets = sc.targets(task)
    axis, spacing = sc.axis_and_spacing([targets[b] for b in bases])
    body = sc.line_loop(comp, "base_cubes", "start_xy", "spacing", "axis") + sc.fill('''    objects = robot.get_observation()["objects"]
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
def _plan_sort(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    targets = sc.targets(task)
    order_check = sc.first(task, "order")
    ordered = list(order_check["objs"]) if order_check else list(targets)
    axis, spacing = sc.axis_and_spacing([targets[n] for n in ordered])
    names = [n for n in (obs.get("objects") or {}) if n in ordered]  # scene order: the skill does the sorting
    body = sc.fill('''    objects = robot.get_observation()["objects"]
    ordered = []
    for colour in colour_order:
        for name in cube_names:
            if objects[name]["color"] == colour and name not in ordered:
                ordered.append(name)
    for name in cube_names:
        if name not in ordered:
            ordered.append(name)
    robot.log(f"colour order: {ordered}")
''') + sc.line_loop(comp, "ordered", "start_xy", "spacing", "axis") + '''    ok = True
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
def _plan_l_shape(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    targets = sc.targets(task)
    names = list(targets)
    corner = targets[names[0]]
    arms = sorted(names[1:], key=lambda n: -abs(targets[n][0] - corner[0]))  # x arm first
    spacing = round(abs(targets[arms[0]][0] - corner[0]), 4)
    spacing_y = round(abs(targets[arms[1]][1] - corner[1]), 4)
    names = [names[0]] + arms
    body = sc.fill('''    first = [cube_names[0], cube_names[1]]
''') + sc.line_loop(comp, "first", "corner_xy", "spacing", '"x"') + sc.fill('''    third = [corner_xy[0], corner_xy[1] + spacing_y]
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
def _plan_square(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    targets = sc.targets(task)
    names = sorted(targets, key=lambda n: (round(targets[n][1], 3), targets[n][0]))  # row by row
    corner = targets[names[0]]
    spacing = round(abs(targets[names[1]][0] - corner[0]), 4)
    spacing_y = round(abs(targets[names[2]][1] - corner[1]), 4)
    body = (sc.fill('''    rows = [[cube_names[0], cube_names[1]], [cube_names[2], cube_names[3]]]
    row0 = rows[0]
    row1 = rows[1]
    second = [corner_xy[0], corner_xy[1] + spacing_y]
''') + sc.line_loop(comp, "row0", "corner_xy", "spacing", '"x"') + sc.line_loop(comp, "row1", "second", "spacing", '"x"')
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
def _plan_staircase(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    targets = sc.targets(task)
    columns: list[list[str]] = []
    for c in task.checks:
        if c.get("check") == "stack":
            columns.append(list(c["objs"]))
        elif c.get("check") == "on_table" and c["obj"] in targets:
            columns.append([c["obj"]])
    columns.sort(key=len)
    bases = [col[0] for col in columns]
    axis, spacing = sc.axis_and_spacing([targets[b] for b in bases])
    flat = [n for col in columns for n in col]
    comp.helper(sc.LINE_POINT)
    comp.helper(sc.NEAR)
    if comp.has("stack_cubes", "top_cube", "bottom_cube"):
        put_on = '''            if not skills.call("stack_cubes", top_cube=cube_names[k], bottom_cube=below):
                return False
'''
    else:
        put_on = sc.fill('''            objects = robot.get_observation()["objects"]
            p = robot.get_object_position(below)
            z = p[2] + (objects[below]["size"][2] + objects[cube_names[k]]["size"][2]) / 2
            if not $place:
                return False
''', place=comp.place("cube_names[k]", "[p[0], p[1]]", "z"))
    body = sc.fill('''    k = 0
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


def plan_generic(task: TaskProposal, obs: Obs, comp: Composer) -> Plan:
    """Any other task: derive placements (object, xy, z) from its checks, supports first."""
    objects = obs.get("objects") or {}
    targets = sc.targets(task)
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
    comp.helper(sc.NEAR)
    body = sc.fill('''    for item in placements:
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
