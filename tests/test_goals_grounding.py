"""Figures a derived goal holds that the words never gave (rvlab.goals.grounding), proved on generated phrasings:
every check a person's words mean is grounded in them, and a length, angle or spot the words do not give is not:
dropped when the reply's other checks move its objects, else named for the model to be asked again."""

from __future__ import annotations

import random

from hypothesis import given, settings, strategies as st

from rvlab.goals.generate import draw_fixture_goal, draw_goal
from rvlab.goals.grounding import CONVENTIONS, ground, said_in, ungrounded
from rvlab.goals.observe import seeded_observation
from rvlab.goals.phrasing import phrase
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.table import free_spots


def _phrased(seed: int, fixtures: bool):
    rng = random.Random(seed)
    goal = draw_fixture_goal(rng) if fixtures else draw_goal(rng, blind_share=0.0)
    return goal, phrase(goal.checks, goal.observation, rng, rng.choice(("name", "colour", "selector")))


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 10**6), st.booleans())
def test_every_check_generated_words_mean_is_grounded_in_them(seed, fixtures):
    goal, said = _phrased(seed, fixtures)
    kept, notes, problems = ground(said.intended, said.text, goal.observation, free_spots(goal.observation))
    assert (kept, notes, problems) == (said.intended, [], [])


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 10**6), st.floats(1.13, 3.7))
def test_a_length_or_angle_the_words_do_not_give_is_ungrounded(seed, factor):
    goal, said = _phrased(seed, False)
    amounts = [(i, arg) for i, c in enumerate(said.intended) for arg in REGISTRY[c["check"]].args
               if arg.unit and isinstance(c.get(arg.name), (int, float))]
    if not amounts:
        return
    i, arg = amounts[0]
    changed = dict(said.intended[i])
    changed[arg.name] = round(changed[arg.name] * factor, 4)
    figures = said_in(said.text)
    if figures.has_amount(changed[arg.name], arg.unit) or changed[arg.name] == CONVENTIONS.get((changed["check"], arg.name)):
        return  # the new figure happens to be one the words give
    assert any(u.startswith(f"{arg.name} = ") for u in ungrounded(changed, figures, goal.observation))

OBS = {"objects": {"cube_red": {"position": [0.45, -0.2, 0.025]}, "cube_blue": {"position": [0.45, 0.0, 0.025]}}}


def test_an_unsaid_figure_beside_a_said_goal_of_its_object_is_dropped():
    checks = [{"check": "near_xy", "obj": "cube_red", "xy": [0.45, -0.2], "tol": 0.01},  # its own start
              {"check": "offset", "obj": "cube_red", "d": "5 cm", "direction": "left", "tol": 0.01}]
    kept, notes, problems = ground(checks, "move cube_red 5 cm to the left", OBS)
    assert kept == checks[1:] and len(notes) == 1 and problems == []


def test_an_unsaid_figure_that_is_its_objects_only_goal_is_asked_again():
    checks = [{"check": "offset", "obj": "cube_red", "d": "0.37 cm", "direction": "right", "tol": 0.01}]
    kept, notes, problems = ground(checks, "put cube_red at x 0.37, y 0.26", OBS)
    assert kept == checks and notes == [] and len(problems) == 1 and problems[0].startswith("checks[0] offset(d = ")


def test_a_swap_spot_a_free_spot_and_a_resting_height_are_given():
    swap = [{"check": "near_xy", "obj": "cube_red", "xy": [0.45, 0.0], "tol": 0.01},
            {"check": "at", "obj": "cube_blue", "xyz": [0.45, -0.2, 0.025], "tol": 0.01}]
    assert ground(swap, "swap cube_red and cube_blue", OBS)[1:] == ([], [])
    spot = [{"check": "near_xy", "obj": "cube_red", "xy": [0.62, 0.1], "tol": 0.01}]
    assert ground(spot, "put cube_red somewhere free", OBS, [(0.62, 0.1)])[1:] == ([], [])
    assert ground(spot, "put cube_red somewhere free", OBS, [(0.3, 0.1)])[2]
    row = [{"check": "spacing", "objs": ["cube_red", "cube_blue"], "d": "8 cm", "axis": "y", "tol": 0.01},
           {"check": "lifted", "obj": "cube_red", "dz": 0.05}]
    assert ground(row, "put cube_red and cube_blue in a row, and lift cube_red", OBS)[1:] == ([], [])


def test_an_unsaid_optional_figure_is_left_out_so_the_default_holds():
    checks = [{"check": "beside", "obj": "cube_red", "ref": "cube_blue", "side": "left", "gap": "0.05 cm",
               "tol": 0.01}]
    kept, notes, problems = ground(checks, "put cube_red right next to cube_blue", OBS)
    assert kept == [{k: v for k, v in checks[0].items() if k != "gap"}] and len(notes) == 1 and problems == []
    said = [dict(checks[0], gap="2 cm")]
    assert ground(said, "put cube_red next to cube_blue, 2 cm between them", OBS) == (said, [], [])


def test_an_offset_in_a_direction_the_words_do_not_say_is_unasked():
    obs = seeded_observation("tabletop", 0)
    offset = {"check": "offset", "obj": "cube_blue", "d": "4 cm", "direction": "right"}
    _, _, problems = ground([offset], "move the blue cube 4 cm further away from the yellow cube", obs)
    assert problems and "direction = 'right'" in problems[0]
    for direction, words in (("right", "move it 4 cm to the right"), ("away_from_robot", "4 cm away from me"),
                             ("-y", "4 cm along -y"), ("+x", "4 cm in the +x direction")):
        assert not ground([{**offset, "direction": direction}], words, obs)[2], words
    assert ground([{**offset, "direction": "+y"}], "4 cm along -y", obs)[2]
