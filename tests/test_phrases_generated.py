"""The phrase rules proved general by generated phrasings: sentences composed from templates over random
objects, distances, directions and referring phrases of random scenes and layouts, each derived into exactly
the checks meant (the intended checks are built beside the sentence, never read back from the rules), and
sentences outside the grammar (two steps, a trailing clause, an unreadable reference) left to the model whole,
never half-matched."""

from __future__ import annotations

import math

from hypothesis import assume, given, settings, strategies as st

from rvlab.goals.observe import seeded_observation
from rvlab.goals.phrases.requests import checks_from_request
from rvlab.goals.predicates_relational import BESIDE_GAP
from rvlab.goals.selectors import NoMatch, resolve
from rvlab.goals.solver import conflict

SCENES = ("tabletop", "six_cubes", "cubes_and_cylinders")
TOL = 0.01
NOUN = {"box": "cube", "cylinder": "cylinder"}


@st.composite
def scene_obs(draw):
    return seeded_observation(draw(st.sampled_from(SCENES)), draw(st.integers(0, 60)))


def _unique_by_colour(obs, name):
    """'the red cube' names `name` only when no other object has its colour and shape."""
    o = obs["objects"][name]
    return sum(1 for p in obs["objects"].values() if p["color"] == o["color"] and p.get("shape") == o.get("shape")) == 1


@st.composite
def phrase_for(draw, obs, name):
    """A way to say one object: its name, its colour and shape, or a referring phrase that picks it."""
    o = obs["objects"][name]
    ways = [name]
    if _unique_by_colour(obs, name):
        ways.append(f"the {o['color']} {NOUN[o.get('shape', 'box')]}")
    for how, word in (("leftmost", "leftmost"), ("rightmost", "rightmost")):
        try:
            if resolve({"select": how, "kind": "object"}, obs) == name:
                ways.append(f"the {word} object")
        except NoMatch:
            pass
    for to, said in [("robot", "the robot")] + ([("box", "the box")] if obs.get("box") else []):
        for how, word, prep in (("nearest", "nearest", "to"), ("furthest", "farthest", "from")):
            kind = "cube" if o.get("shape", "box") == "box" else "cylinder"
            try:
                if resolve({"select": how, "to": to, "kind": kind}, obs) == name:
                    ways.append(f"the {kind} {word} {prep} {said}")
            except NoMatch:
                pass
    return draw(st.sampled_from(ways))


UNITS = (("cm", 0.01), ("centimetres", 0.01), ("mm", 0.001))
OWN_DIRECTIONS = (("to the left", "left"), ("left", "left"), ("to the right", "right"),
                  ("closer to the robot", "towards_robot"), ("towards the robot", "towards_robot"),
                  ("away from the robot", "away_from_robot"), ("along +x", "+x"), ("along -y", "-y"),
                  ("in the -x direction", "-x"), ("along the y axis", "+y"), ("in the x direction", "+x"))


def _tail(obj, obs):
    out = [{"check": "on_table", "obj": obj, "tol": TOL}]
    if len(obs["objects"]) > 1:
        out.append({"check": "unchanged", "except": [obj], "tol": TOL})
    return out


@st.composite
def sentence(draw):
    """(observation, sentence, the checks meant)."""
    obs = draw(scene_obs())
    names = list(obs["objects"])
    obj, a, b = draw(st.permutations(names))[:3]
    form = draw(st.sampled_from(("offset", "offset_by", "offset_ref", "between", "fraction", "beside",
                                 "beside_next")))
    n = draw(st.integers(1, 30))
    unit, scale = draw(st.sampled_from(UNITS))
    d = round(n * scale, 4)
    said_obj = draw(phrase_for(obs, obj))
    verb = draw(st.sampled_from(("move", "put", "place")))
    polite = draw(st.sampled_from(("", "please ", "could you ")))
    stop = draw(st.sampled_from(("", ".", "!")))
    if form in ("offset", "offset_by"):
        words, direction = draw(st.sampled_from(OWN_DIRECTIONS))
        text = f"{verb} {said_obj} {n} {unit} {words}" if form == "offset" else f"{verb} {said_obj} {words} by {n} {unit}"
        meant = {"check": "offset", "obj": obj, "d": d, "direction": direction, "tol": TOL}
    elif form == "offset_ref":
        side = draw(st.sampled_from(("left", "right")))
        text = f"{verb} {said_obj} {n} {unit} to the {side} of {draw(phrase_for(obs, a))}"
        meant = {"check": "offset", "obj": obj, "d": d, "direction": side, "ref": a, "tol": TOL}
    elif form == "between":
        how = draw(st.sampled_from(("halfway between", "midway between", "between", "in the middle between")))
        text = f"{verb} {said_obj} {how} {draw(phrase_for(obs, a))} and {draw(phrase_for(obs, b))}"
        meant = {"check": "between", "obj": obj, "a": a, "b": b, "frac": 0.5, "tol": TOL}
    elif form == "fraction":
        pct = draw(st.integers(1, 99))
        words, frac = draw(st.sampled_from((("a third", 1 / 3), ("two thirds", 2 / 3), ("a quarter", 0.25),
                                            ("three quarters", 0.75), ("halfway", 0.5), (f"{pct}%", pct / 100))))
        way = "" if words == "halfway" else " of the way"
        text = f"{verb} {said_obj} {words}{way} from {draw(phrase_for(obs, a))} to {draw(phrase_for(obs, b))}"
        meant = {"check": "between", "obj": obj, "a": a, "b": b, "frac": round(frac, 4), "tol": TOL}
    else:
        side = draw(st.sampled_from(("left", "right")))
        ref = draw(phrase_for(obs, a))
        text = (f"{verb} {said_obj} to the {side} of {ref}" if form == "beside" else
                f"{verb} {said_obj} next to {ref} on its {side}")
        meant = {"check": "beside", "obj": obj, "ref": a, "side": side, "gap": BESIDE_GAP, "tol": TOL}
    return obs, polite + text + stop, [meant] + _tail(obj, obs)


@settings(max_examples=150, deadline=None)
@given(sentence())
def test_a_generated_relational_phrasing_derives_exactly_the_checks_meant(drawn):
    obs, text, meant = drawn
    got = checks_from_request(text, obs)
    assert got is not None, text
    assert [{k: (round(v, 4) if isinstance(v, float) else v) for k, v in c.items()} for c in got] == meant, text


UNREAD_STEPS = (" and put {o} on top of it", " then swap them", ", and leave {o} where it was",
                " so that it touches {o}", " before moving {o}", ", then put {o} where it was before")
READ_STEPS = ((", then put {o} in the box", {"check": "in_box", "obj": "{o}", "tol": TOL}),
              (" and then lift {o}", {"check": "lifted", "obj": "{o}", "dz": 0.05}),
              ("; {o} goes into the box", {"check": "in_box", "obj": "{o}", "tol": TOL}))


@settings(max_examples=120, deadline=None)
@given(sentence(), st.sampled_from(UNREAD_STEPS), st.data())
def test_a_phrasing_with_a_second_step_no_rule_reads_is_left_to_the_model_whole(drawn, step, data):
    obs, text, _ = drawn
    other = data.draw(st.sampled_from(list(obs["objects"])))
    assert checks_from_request(text.rstrip(".!") + step.format(o=other), obs) is None


@settings(max_examples=120, deadline=None)
@given(sentence(), st.sampled_from(READ_STEPS), st.data())
def test_a_second_step_a_rule_reads_joins_the_first_in_one_goal(drawn, step, data):
    """Both clauses' checks, the first's object on the table unless the second rests it elsewhere (raised, in
    the box), and one guard for what neither moves; nothing when the goal solver proves the two cannot hold
    together (the same object boxed and moved along the table, say)."""
    obs, text, meant = drawn
    other = data.draw(st.sampled_from(list(obs["objects"])))
    words, second = step[0].format(o=other), {k: v.format(o=other) if isinstance(v, str) else v
                                              for k, v in step[1].items()}
    got = checks_from_request(text.rstrip(".!") + words, obs)
    relation = meant[0]
    moved = list(dict.fromkeys([relation["obj"], other]))
    others = [n for n in obs["objects"] if n not in moved]
    expected = [relation, second] + ([{"check": "on_table", "obj": relation["obj"], "tol": TOL}]
                                     if other != relation["obj"] else []) + (
        [{"check": "unchanged", "except": moved, "tol": TOL}] if others else [])
    if conflict(expected, obs) is not None:
        assert got is None, text + words
    else:
        assert got == expected, text + words


@settings(max_examples=150, deadline=None)
@given(scene_obs(), st.data())
def test_a_referring_phrase_never_becomes_the_object_it_refers_to(obs, data):
    names = list(obs["objects"])
    ref = data.draw(st.sampled_from(names))
    # references this grammar does not read: their object is never the reference itself, nor a guess
    unread = data.draw(st.sampled_from((f"the cube next to {ref}", f"the one left of {ref}",
                                        f"the cube behind {ref}", f"the object near {ref}",
                                        f"the second cube from {ref}")))
    for template in ("put {x} in the box", "lift {x} by 5 cm", "stack {x} on {y}", "move {x} 10 cm to the left",
                     "put {x} halfway between {y} and {z}"):
        others = [n for n in names if n != ref]
        assume(len(others) >= 2)
        text = template.format(x=unread, y=others[0], z=others[1])
        assert checks_from_request(text, obs) is None, text


@settings(max_examples=100, deadline=None)
@given(scene_obs(), st.data())
def test_a_referring_phrase_read_whole_names_the_object_the_scene_measures(obs, data):
    """'the cube nearest to X' picks the cube nearest to X's start (never X), measured here independently."""
    names = [n for n, o in obs["objects"].items() if o.get("shape", "box") == "box"]
    assume(len(names) >= 3)
    ref = data.draw(st.sampled_from(names))
    x, y = obs["objects"][ref]["position"][:2]
    dist = sorted((math.hypot(obs["objects"][n]["position"][0] - x, obs["objects"][n]["position"][1] - y), n)
                  for n in names if n != ref)
    assume(dist[1][0] - dist[0][0] > 0.01)  # a clear nearest
    got = checks_from_request(f"put the cube nearest to {ref} in the box", obs)
    assert got is not None and got[0] == {"check": "in_box", "obj": dist[0][1], "tol": TOL}


TWO_AS_ONE = ("move {x} 5 cm to the left", "put {x} 8 cm to the right of {z}", "put {x} next to {z} on its right",
              "place {x} halfway between {z} and {w}", "put {x} in the box", "stack {x} on {z}", "lift {x}",
              "move {x} to 0.5, 0.1")


@settings(max_examples=120, deadline=None)
@given(scene_obs(), st.sampled_from(TWO_AS_ONE), st.data())
def test_two_objects_said_where_one_belongs_are_left_to_the_model(obs, form, data):
    """'cube_red cube_blue' (or 'the red cube cube_blue') where one object belongs names no object: a rule that
    took the first would verify a narrower goal than the request, and keep the other where it is."""
    x, y, z, w = data.draw(st.permutations(list(obs["objects"])))[:4]
    two = f"{data.draw(phrase_for(obs, x))} {data.draw(phrase_for(obs, y))}"
    assert checks_from_request(form.format(x=two, z=z, w=w), obs) is None
