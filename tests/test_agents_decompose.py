"""Sub-goals from a task's checks: distinct box spots, towers on their support's final centre, a swap broken by a
free spot, learned skills re-targeted to a sub-goal when they were verified on a task of the same kind."""

from __future__ import annotations

from types import SimpleNamespace

from test_agents_support import moved, scene

from rvlab.agents.decompose import decompose
from rvlab.goals import vocabulary as ck
import random
from typing import Any
from rvlab.agents import prompts
from rvlab.agents.skill_cover import is_position, sequence_lists, sequence_params
from rvlab.agents.skill_validation import pairing_problems

OBS = scene()  # cube_red [0.45, -0.2], cube_green [0.55, -0.1], cube_blue [0.45, 0.0], cube_yellow [0.6, 0.08], box


def norm(checks):
    out, problems = ck.validate_checks(checks, list(OBS["objects"]) + ["box"])
    assert problems == []
    return out


def steps(d):
    return [(s.obj, s.action, s.target) for s in d.subgoals]


def test_two_objects_in_the_box_get_distinct_spots_on_its_floor():
    d = decompose(norm([{"check": "in_box", "obj": "cube_green"}, {"check": "in_box", "obj": "cube_blue"}]), OBS)
    (a, b) = d.subgoals
    bx, by, floor = OBS["box"]["position"]
    assert a.action == b.action == "in_box" and a.target[2] == b.target[2] == round(floor + 0.025, 4)
    assert abs(a.target[0] - b.target[0]) >= 0.05 and a.target[1] == b.target[1] == by  # side by side along x
    for s in (a, b):  # inside the walls
        assert abs(s.target[0] - bx) + 0.025 <= OBS["box"]["size"][0] / 2
    assert 'cube_name="cube_green"' in a.call and "target_z=" in a.call


def test_a_tower_at_a_spot_stacks_on_the_supports_final_centre_bottom_first():
    d = decompose(norm([{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1]},
                        {"check": "stack", "objs": ["cube_red", "cube_green", "cube_blue"]}]), OBS)
    assert steps(d) == [("cube_red", "place", [0.5, 0.1, 0.025]), ("cube_green", "stack_on", [0.5, 0.1, 0.075]),
                        ("cube_blue", "stack_on", [0.5, 0.1, 0.125])]


def test_on_top_of_an_object_that_stays_uses_where_it_is_now():
    d = decompose(norm([{"check": "on_top", "a": "cube_yellow", "b": "cube_blue"}]), OBS)
    assert steps(d) == [("cube_yellow", "stack_on", [0.45, 0.0, 0.075])] and d.subgoals[0].support == "cube_blue"


def test_a_tower_on_an_object_where_it_stands_builds_on_it_and_leaves_it_put():
    d = decompose(norm([{"check": "stack", "objs": ["cube_blue", "cube_green", "cube_red"]},
                        {"check": "unchanged", "except": ["cube_green", "cube_red"]}]), OBS)
    assert steps(d) == [("cube_green", "stack_on", [0.45, 0.0, 0.075]), ("cube_red", "stack_on", [0.45, 0.0, 0.125])]
    assert d.notes == []


def meets(checks, obs, d) -> bool:
    """Do the checks pass with every sub-goal's object at its target (the predicted final state)?"""
    return all(r.passed for r in ck.evaluate_all(checks, obs, moved(obs, **{s.obj: s.target for s in d.subgoals})))


def test_a_column_bottom_that_is_not_on_the_table_is_set_on_the_table_first():
    raised = {**OBS, "objects": {**OBS["objects"], "cube_blue": {**OBS["objects"]["cube_blue"],
                                                                  "position": [0.45, 0.0, 0.075]}}}
    checks = norm([{"check": "stack", "objs": ["cube_blue", "cube_green"]}])
    d = decompose(checks, raised)
    assert [(s.obj, s.action) for s in d.subgoals] == [("cube_blue", "place"), ("cube_green", "stack_on")]
    assert d.subgoals[0].target[2] == 0.025 and meets(checks, raised, d) and d.notes == []


def test_a_spot_fixed_by_distance_side_and_line_from_a_neighbour_continues_a_row():
    d = decompose(norm([{"check": "spacing", "objs": ["cube_blue", "cube_red", "cube_yellow"], "d": 0.12, "axis": "y"},
                        {"check": "aligned", "objs": ["cube_blue", "cube_red", "cube_yellow"], "axis": "y"},
                        {"check": "order", "objs": ["cube_yellow", "cube_red", "cube_blue"], "axis": "y"},
                        {"check": "unchanged", "except": ["cube_red", "cube_yellow"]}]), OBS)
    assert steps(d) == [("cube_red", "place", [0.45, -0.12, 0.025]), ("cube_yellow", "place", [0.45, -0.24, 0.025])]
    assert d.notes == []  # the row is implied by the targets


def test_a_distance_without_a_side_or_without_a_line_still_gets_a_sub_goal_that_meets_it():
    spacing = {"check": "spacing", "objs": ["cube_blue", "cube_red"], "d": 0.12, "axis": "y"}
    for extra in ([{"check": "aligned", "objs": ["cube_blue", "cube_red"], "axis": "y"}],
                  [{"check": "order", "objs": ["cube_red", "cube_blue"], "axis": "y"}]):
        checks = norm([spacing, *extra, {"check": "unchanged", "except": ["cube_red"]}])
        d = decompose(checks, OBS)
        assert [s.obj for s in d.subgoals] == ["cube_red"] and meets(checks, OBS, d) and d.notes == []


def test_a_swap_moves_one_object_out_of_the_way_first():
    d = decompose(norm([{"check": "near_xy", "obj": "cube_red", "xy": [0.45, 0.0]},
                        {"check": "near_xy", "obj": "cube_blue", "xy": [0.45, -0.2]}]), OBS)
    (park, first, last) = d.subgoals
    assert park.action == "out_of_the_way" and last.obj == park.obj and last.target[:2] == [0.45, 0.0]
    assert first.obj == "cube_blue" and first.target[:2] == [0.45, -0.2]
    for name, o in OBS["objects"].items():  # the parking spot is free
        assert abs(park.target[0] - o["position"][0]) > 0.05 or abs(park.target[1] - o["position"][1]) > 0.05


def test_a_pyramid_top_rests_across_both_bases():
    d = decompose(norm([{"check": "near_xy", "obj": "cube_red", "xy": [0.448, 0.11]},
                        {"check": "near_xy", "obj": "cube_green", "xy": [0.512, 0.11]},
                        {"check": "on_top", "a": "cube_blue", "b": ["cube_red", "cube_green"]}]), OBS)
    assert steps(d)[-1] == ("cube_blue", "stack_on", [0.48, 0.11, 0.075])
    assert "onto cube_red and cube_green" in d.subgoals[-1].text


def test_goals_without_a_sub_goal_are_named_and_rows_with_targets_are_not():
    lifted = decompose(norm([{"check": "lifted", "obj": "cube_red", "dz": 0.1},
                             {"check": "unchanged", "except": ["cube_red"]}]), OBS)
    assert lifted.subgoals == [] and len(lifted.notes) == 1  # nothing may carry it that high: it must be held
    assert lifted.notes[0].startswith("lifted(obj=cube_red") and "held up" in lifted.notes[0]
    row = decompose(norm([{"check": "near_xy", "obj": "cube_red", "xy": [0.35, 0.1]},
                          {"check": "near_xy", "obj": "cube_green", "xy": [0.43, 0.1]},
                          {"check": "aligned", "objs": ["cube_red", "cube_green"], "axis": "x"}]), OBS)
    assert len(row.subgoals) == 2 and row.notes == []
    assert decompose([], OBS).prompt_text() == ""


def test_an_impossible_goal_gets_no_sub_goal_and_a_note_naming_the_conflict():
    for clash in ([{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1]},
                   {"check": "near_xy", "obj": "cube_green", "xy": [0.5, 0.1]},
                   {"check": "on_table", "obj": "cube_red"}, {"check": "on_table", "obj": "cube_green"}],
                  [{"check": "on_table", "obj": "cube_red"}, {"check": "height_of", "obj": "cube_red", "z": 0.2}]):
        d = decompose(norm(clash), OBS)
        assert d.subgoals == [] and len(d.notes) == 1 and d.prompt_text() == ""
        assert all(c["check"] + "(" in d.notes[0] for c in clash)  # every check in conflict is named


def assert_clear_of(target, name):
    o = OBS["objects"][name]["position"]
    assert abs(target[0] - o[0]) >= 0.08 - 1e-9 or abs(target[1] - o[1]) >= 0.1 - 1e-9, (target, name)


THREE = ["cube_red", "cube_green", "cube_blue"]


def test_a_row_no_check_anchors_is_set_at_free_spots_in_its_order():
    checks = norm([{"check": "aligned", "objs": THREE, "axis": "y"},
                   {"check": "spacing", "objs": THREE, "d": 0.1, "axis": "y"},
                   {"check": "order", "objs": THREE, "axis": "y"},
                   {"check": "unchanged", "except": THREE}])
    d = decompose(checks, OBS)
    targets = {s.obj: s.target for s in d.subgoals}
    assert sorted(targets) == sorted(THREE) and all(s.action == "place" for s in d.subgoals)
    assert all(r.passed for r in ck.evaluate_all(checks, OBS, moved(OBS, **{s.obj: s.target for s in d.subgoals}))), d.to_dict()
    for t in targets.values():
        assert_clear_of(t, "cube_yellow")
        bx, by = OBS["box"]["position"][:2]
        assert abs(t[0] - bx) >= 0.13 - 1e-9 or abs(t[1] - by) >= 0.15 - 1e-9, t
    assert d.notes == []  # the row is implied by the chosen spots


def test_a_row_runs_the_way_its_order_check_says():
    d = decompose(norm([{"check": "spacing", "objs": THREE, "d": 0.1, "axis": "x"},
                        {"check": "order", "objs": list(reversed(THREE)), "axis": "x"}]), OBS)
    xs = [next(s.target[0] for s in d.subgoals if s.obj == n) for n in THREE]
    assert xs[0] > xs[1] > xs[2] and abs(xs[0] - xs[1] - 0.1) < 1e-6


def test_a_row_too_tight_for_the_open_fingers_is_left_to_the_skill():
    d = decompose(norm([{"check": "spacing", "objs": THREE, "d": 0.07, "axis": "y"},
                        {"check": "aligned", "objs": THREE, "axis": "y"}]), OBS)
    assert d.subgoals == [] and any(n.startswith("spacing(") and "not a sub-goal" in n for n in d.notes)


def test_further_along_an_axis_than_an_object_that_stays_goes_past_it_by_the_gap():
    checks = norm([{"check": "order", "objs": ["cube_blue", "cube_red"], "axis": "y", "min_gap": 0.1},
                   {"check": "on_table", "obj": "cube_red"}, {"check": "unchanged", "except": ["cube_red"]}])
    (step,) = decompose(checks, OBS).subgoals
    assert step.obj == "cube_red" and step.action == "place"
    assert step.target[1] >= OBS["objects"]["cube_blue"]["position"][1] + 0.1 + 0.01 - 1e-9
    for other in ("cube_green", "cube_blue", "cube_yellow"):
        assert_clear_of(step.target, other)


def test_higher_than_an_object_that_stays_rests_on_it():
    checks = norm([{"check": "order", "objs": ["cube_green", "cube_yellow"], "axis": "z", "min_gap": 0.04},
                   {"check": "unchanged", "except": ["cube_yellow"]}])
    d = decompose(checks, OBS)
    assert steps(d) == [("cube_yellow", "stack_on", [0.55, -0.1, 0.075])] and d.subgoals[0].support == "cube_green"
    higher = decompose(norm([{"check": "order", "objs": ["cube_green", "cube_yellow"], "axis": "z", "min_gap": 0.06},
                             {"check": "unchanged", "except": ["cube_yellow"]}]), OBS)
    assert higher.subgoals == []  # resting on it would not clear the gap: the skill's to choose


def test_an_order_between_two_objects_that_may_both_move_moves_the_fewest():
    checks = norm([{"check": "order", "objs": ["cube_blue", "cube_red"], "axis": "y", "min_gap": 0.1}])
    d = decompose(checks, OBS)
    assert len(d.subgoals) == 1 and meets(checks, OBS, d) and d.notes == []


def learned(name, params, task_checks):
    return SimpleNamespace(name=name, kwargs=[SimpleNamespace(name=k, default=v, default_source=None)
                                              for k, v in params.items()],
                           description="", provenance=SimpleNamespace(source="learned",
                                                                      extra={"learned_task": {"checks": task_checks}}))


STACK = learned("stack_cubes", {"top_cube": "cube_red", "bottom_cube": "cube_green"},
                [{"check": "on_top", "a": "cube_red", "b": "cube_green"}, {"check": "unchanged", "except": ["cube_red"]}])
PLACE = learned("place_cube_at", {"cube_name": "cube_red", "target_xy": [0.5, 0.11]},
                [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.11]}, {"check": "on_table", "obj": "cube_red"}])
BOX = learned("put_cube_in_box", {"cube_name": "cube_red"}, [{"check": "in_box", "obj": "cube_red"}])


def test_learned_skills_are_retargeted_to_the_sub_goals_they_cover():
    d = decompose(norm([{"check": "near_xy", "obj": "cube_yellow", "xy": [0.38, 0.1]},
                        {"check": "on_top", "a": "cube_blue", "b": "cube_yellow"}]), OBS, [STACK, PLACE])
    assert [s.covered_by for s in d.subgoals] == ["place_cube_at", "stack_cubes"]
    assert d.subgoals[0].call == 'skills.call("place_cube_at", cube_name="cube_yellow", target_xy=[0.38, 0.1])'
    assert d.subgoals[1].call == 'skills.call("stack_cubes", top_cube="cube_blue", bottom_cube="cube_yellow")'


def test_a_learned_skill_that_cannot_express_the_sub_goal_is_not_used():
    one = decompose(norm([{"check": "in_box", "obj": "cube_blue"}]), OBS, [BOX])
    assert one.subgoals[0].covered_by == "put_cube_in_box"
    two = decompose(norm([{"check": "in_box", "obj": "cube_green"}, {"check": "in_box", "obj": "cube_blue"}]), OBS, [BOX])
    assert {s.covered_by for s in two.subgoals} == {"pick_and_place_cube"}  # it would put both at the centre
    pyramid_top = decompose(norm([{"check": "on_top", "a": "cube_blue", "b": ["cube_red", "cube_green"]}]), OBS, [STACK])
    assert pyramid_top.subgoals[0].covered_by == "pick_and_place_cube"


def test_the_prompt_shows_learned_calls_only_when_one_skill_does_every_step():
    mixed = decompose(norm([{"check": "near_xy", "obj": "cube_yellow", "xy": [0.38, 0.1]},
                            {"check": "on_top", "a": "cube_blue", "b": "cube_yellow"}]), OBS, [STACK, PLACE])
    text = mixed.prompt_text()
    assert "place_cube_at" not in text and "stack_cubes" not in text and text.count("pick_and_place_cube") == 2
    assert [s.covered_by for s in mixed.subgoals] == ["place_cube_at", "stack_cubes"]  # still recorded
    same = decompose(norm([{"check": "near_xy", "obj": "cube_yellow", "xy": [0.38, 0.1]},
                           {"check": "near_xy", "obj": "cube_red", "xy": [0.38, -0.1]}]), OBS, [PLACE])
    assert same.prompt_text().count('skills.call("place_cube_at"') == 2


ROW_TASK = [{"check": "near_xy", "obj": o, "xy": xy} for o, xy in
            (("cube_red", [0.35, 0.11]), ("cube_green", [0.43, 0.11]), ("cube_blue", [0.51, 0.11]))]
ROW = learned("arrange_in_row", {"cube_names": ["cube_red", "cube_green", "cube_blue"],
                                 "targets": [[0.35, 0.11], [0.43, 0.11], [0.51, 0.11]]}, ROW_TASK)
MIXED = learned("build_pyramid", {"cube_names": ["cube_red", "cube_green", "cube_blue"],
                                  "targets": [[0.448, 0.11], [0.512, 0.11], [0.48, 0.11, 0.075]]},
                [{"check": "near_xy", "obj": "cube_red", "xy": [0.448, 0.11]},
                 {"check": "near_xy", "obj": "cube_green", "xy": [0.512, 0.11]},
                 {"check": "on_top", "a": "cube_blue", "b": ["cube_red", "cube_green"]}])
SQUARE = [{"check": "near_xy", "obj": o, "xy": xy} for o, xy in
          (("cube_red", [0.53, -0.3]), ("cube_green", [0.63, -0.3]), ("cube_blue", [0.53, -0.2]),
           ("cube_yellow", [0.63, -0.2]))]
TOWER = [{"check": "near_xy", "obj": "cube_red", "xy": [0.62, -0.28]},
         {"check": "stack", "objs": ["cube_red", "cube_green", "cube_yellow"]}]


def test_a_learned_row_skill_does_every_table_placement_of_a_new_task_in_one_call():
    d = decompose(norm(SQUARE), OBS, [ROW])
    assert d.whole_by == "arrange_in_row" and d.shown_skills() == ["arrange_in_row"]
    assert d.whole_call == ('skills.call("arrange_in_row", cube_names=["cube_red", "cube_green", "cube_blue", '
                            '"cube_yellow"], targets=[[0.53, -0.3], [0.63, -0.3], [0.53, -0.2], [0.63, -0.2]])')
    text = d.prompt_text()
    assert "All of them in one call of the learned skill arrange_in_row" in text and d.whole_call in text
    assert text.splitlines()[-1].endswith('cube_names=["cube_red", "cube_green", "cube_blue", "cube_yellow"], '
                                          'targets=[[0.53, -0.3], [0.63, -0.3], [0.53, -0.2], [0.63, -0.2]]')


def test_a_skill_that_only_took_table_targets_is_not_offered_for_a_tower():
    d = decompose(norm(TOWER), OBS, [ROW])
    assert d.whole_call == "" and "one call of the learned skill" not in d.prompt_text()
    # the parameters carry every object's full target centre instead
    assert d.parameters() == ('cube_names=["cube_red", "cube_green", "cube_yellow"], '
                              'targets=[[0.62, -0.28, 0.025], [0.62, -0.28, 0.075], [0.62, -0.28, 0.125]]')


def test_a_skill_learned_with_table_and_raised_targets_says_each_the_way_it_learned_it():
    d = decompose(norm(TOWER), OBS, [MIXED])
    assert d.whole_by == "build_pyramid"
    assert d.whole_call.endswith('targets=[[0.62, -0.28], [0.62, -0.28, 0.075], [0.62, -0.28, 0.125]])')


def test_a_sequence_skill_whose_defaults_are_not_its_tasks_targets_is_not_trusted():
    stale = learned("arrange_in_row", {"cube_names": ["cube_red", "cube_green", "cube_blue"],
                                       "targets": [[0.3, 0.3], [0.43, 0.11], [0.51, 0.11]]}, ROW_TASK)
    assert decompose(norm(SQUARE), OBS, [stale]).whole_call == ""
    one_step = decompose(norm([{"check": "near_xy", "obj": "cube_red", "xy": [0.37, 0.0]}]), OBS, [ROW])
    assert one_step.whole_call == ""  # one object: its own sub-goal call, not a list


def test_one_sub_goal_gives_its_calls_arguments_as_the_run_parameters():
    d = decompose(norm([{"check": "near_xy", "obj": "cube_blue", "xy": [0.35, 0.3]},
                        {"check": "on_table", "obj": "cube_blue"}]), OBS)
    assert d.parameters() == 'cube_name="cube_blue", target_xy=[0.35, 0.3], target_z=0.025'
    assert d.prompt_text().splitlines()[-1] == ("run() keyword parameters with this task's values (use them as the "
                                                'defaults): cube_name="cube_blue", target_xy=[0.35, 0.3], target_z=0.025')


def test_a_learned_skill_whose_default_position_cannot_be_retargeted_does_not_cover_the_step():
    # learned on "stack cube_red on cube_green": target_xy is where cube_green stood, which no check names
    stale_stack = learned("stack_two_cubes", {"cube_name": "cube_red", "target_xy": [0.55, -0.1], "target_z": 0.075},
                          [{"check": "on_top", "a": "cube_red", "b": "cube_green"},
                           {"check": "unchanged", "except": ["cube_red"]}])
    d = decompose(norm([{"check": "on_top", "a": "cube_yellow", "b": "cube_blue"}]), OBS, [stale_stack])
    assert d.subgoals[0].covered_by == "pick_and_place_cube"
    assert d.subgoals[0].call == ('skills.call("pick_and_place_cube", cube_name="cube_yellow", target_xy=[0.45, 0], '
                                  'target_z=0.075)')


def test_a_swap_is_not_offered_as_one_call_of_a_sequence_skill():
    """A swap parks one object first, so it moves twice; a sequence skill was verified moving each object once
    and its own check judges every name at the target beside it (a recorded swap failed that way)."""
    swap = [{"check": "near_xy", "obj": "cube_red", "xy": [0.45, 0.0]},
            {"check": "near_xy", "obj": "cube_blue", "xy": [0.45, -0.2]}]
    d = decompose(norm(swap), OBS, [ROW])
    assert [s.obj for s in d.subgoals].count("cube_red") == 2
    assert d.whole_call == "" and d.whole_by == ""


# ---- sequence_lists and is_position agree with the copies they replaced (oracles on generated defaults) ----

def _old_sequence_params(params: dict[str, Any]) -> tuple[str, str, list[str], list[list[float]]] | None:
    names = [(k, v) for k, v in params.items()
             if isinstance(v, list) and len(v) >= 2 and all(isinstance(n, str) for n in v)]
    targets = [(k, v) for k, v in params.items()
               if isinstance(v, list) and len(v) >= 2 and all(isinstance(t, list) and len(t) in (2, 3) and
                                                              all(isinstance(c, (int, float)) for c in t) for t in v)]
    if len(names) != 1 or len(targets) != 1 or len(names[0][1]) != len(targets[0][1]):
        return None
    return names[0][0], targets[0][0], list(names[0][1]), [list(t) for t in targets[0][1]]


def _old_is_point(value: Any) -> bool:
    return (isinstance(value, list) and len(value) in (2, 3)
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in value))


def _old_pairing_found(params: dict[str, Any]) -> bool:
    names = [(k, v) for k, v in params.items() if isinstance(v, list) and v and all(isinstance(n, str) for n in v)]
    spots = [(k, v) for k, v in params.items() if isinstance(v, list) and v and all(_old_is_point(t) for t in v)]
    return not (len(names) != 1 or len(spots) != 1 or len(names[0][1]) == len(spots[0][1]))


def _coord(rng: random.Random) -> Any:
    return rng.choice([rng.uniform(-1, 1)] * 6 + [rng.randint(-2, 2), rng.random() < 0.5])


def _point(rng: random.Random) -> Any:
    if rng.random() < 0.05:
        return (_coord(rng), _coord(rng))
    return [_coord(rng) for _ in range(rng.choice([1, 2, 2, 2, 3, 3, 3, 4]))]


def _value(rng: random.Random) -> Any:
    size = rng.choice([0, 1, 2, 2, 3, 4])
    kind = rng.choice([0, 0, 1, 1, 1, 2, 3, 4, 5, 6])
    if kind == 0:
        return [rng.choice(["cube_red", "cube_blue", "cube_green"]) for _ in range(size)]
    if kind == 1:
        return [_point(rng) for _ in range(size)]
    if kind == 2:
        return [rng.choice([_point(rng), "cube_red"]) for _ in range(size)]
    return [_point(rng), "cube_red", _coord(rng), None][kind - 3]


def _defaults(n: int, seed: int) -> list[dict[str, Any]]:
    rng = random.Random(seed)
    keys = ["cubes", "names", "targets", "spots", "z", "cube_name"]
    return [{k: _value(rng) for k in rng.sample(keys, rng.randint(0, 4))} for _ in range(n)]


CASES = _defaults(3000, 7)


def test_the_cases_reach_every_answer() -> None:
    assert sum(_old_sequence_params(p) is not None for p in CASES) > 20
    assert sum(_old_pairing_found(p) for p in CASES) > 20


def test_sequence_params_answers_as_before() -> None:
    for params in CASES:
        assert sequence_params(prompts.SkillInfo("run", params=dict(params))) == _old_sequence_params(params), params


def test_pairing_problems_fires_as_before() -> None:
    for params in CASES:
        assert bool(pairing_problems(params)) == _old_pairing_found(params), params


def test_is_position_is_the_old_point_test() -> None:
    rng = random.Random(11)
    for v in [_point(rng) for _ in range(500)] + [_value(rng) for _ in range(500)]:
        assert is_position(v) == _old_is_point(v), v


def test_pairing_wording_is_unchanged() -> None:
    params = {"cubes": ["cube_red", "cube_blue", "cube_green"], "targets": [[0.5, 0.1], [0.5, -0.1]]}
    assert pairing_problems(params, [(0.5, 0.1, 0.025), (0.5, -0.1, 0.025), (0.5, 0.1, 0.075)]) == [
        "run()'s default targets has 2 entries for the 3 names in cubes, so cube_green would get no target: use "
        "targets=[[0.5, 0.1, 0.025], [0.5, -0.1, 0.025], [0.5, 0.1, 0.075]], the sub-goals' target centres in "
        "their order"]


def test_sequence_lists_keeps_unequal_lengths() -> None:
    params = {"cubes": ["cube_red", "cube_blue"], "targets": [[0.5, 0.1]], "z": 0.1}
    assert sequence_lists(params) == (("cubes", ["cube_red", "cube_blue"]), ("targets", [[0.5, 0.1]]))
    assert sequence_lists(params, min_len=2) is None
    assert sequence_params(prompts.SkillInfo("run", params=params)) is None


def test_a_skill_learned_by_pushing_a_wide_object_covers_no_pick_and_place():
    """Learned on near_xy of an object too wide to grasp, the skill pushed it (loop.storing records the pushed
    objects): offered to set a cube down it would push the cube along the table, so it covers no sub-goal,
    while the same skill learned on a graspable object does."""
    checks = norm([{"check": "near_xy", "obj": "cube_yellow", "xy": [0.38, 0.1]}])
    pushed = learned("place_cube", {"obj": "cube_red", "target_xy": [0.5, 0.11]},
                     [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.11]}])
    pushed.provenance.extra["learned_moves"] = {"pushed": ["cube_red"], "fixture_kinds": {}}
    assert [s.covered_by for s in decompose(checks, OBS, [PLACE]).subgoals] == ["place_cube_at"]
    assert [s.covered_by for s in decompose(checks, OBS, [pushed]).subgoals] == ["pick_and_place_cube"]
