"""`rvlab bench words` judging (rvlab.bench.words_judge) with stand-in derivers, and the phrase rules on generated
phrasings of the forms they know: a derivation of the intended checks is meant, one naming another object or
target is wrong, invalid or impossible checks are refused; the rules are never wrong."""

from __future__ import annotations

import random

from rvlab.bench.words import ALL_SCENES, derive_with, run_words_bench
from rvlab.bench.words_judge import Derivation, judge, skill_part
from rvlab.goals.generate import draw_goal
from rvlab.goals.observe import seeded_observation
from rvlab.goals.phrasing import phrasings
from rvlab.goals.predicates import normalize

TOL = 0.01


def test_a_derivation_of_the_intended_checks_is_meant_on_every_scene():
    result = run_words_bench(24, 1, ALL_SCENES, 2, lambda p, obs: Derivation(list(p.intended), "model"))
    assert result["phrasings"] == 48
    assert result["overall"]["meant"] == 48, [r["failed"] for r in result["results"] if r["outcome"] != "meant"]
    assert set(result["by_reference"]) == {"name", "colour", "selector"}
    assert {"workshop", "tabletop"} <= {r["scene"] for r in result["results"]}


def _shifted(checks):
    """The intended checks with every written spot 12 cm further along x: another target, still a valid goal."""
    out = []
    for c in checks:
        key = "xy" if c["check"] == "near_xy" else "xyz" if c["check"] == "at" else None
        out.append({**c, key: [round(c[key][0] + 0.12, 4), *c[key][1:]]} if key else dict(c))
    return out


def test_a_derivation_naming_another_target_is_never_meant():
    result = run_words_bench(40, 2, ("tabletop", "six_cubes", "cubes_and_cylinders"), 1,
                             lambda p, obs: Derivation(_shifted(p.intended), "model"))
    moved = [r for r in result["results"] if r["derived"] != r["intended"]]
    kept = [r for r in result["results"] if r["derived"] == r["intended"]]
    assert moved and kept
    assert all(r["outcome"] in ("wrong", "refused") for r in moved)
    assert sum(r["outcome"] == "wrong" for r in moved) >= 3  # the rest clash with the other checks: refused
    assert all(r["outcome"] == "meant" for r in kept)
    wrong = next(r for r in moved if r["outcome"] == "wrong")
    assert any(f.startswith(("near_xy", "at")) for f in wrong["failed"])
    assert len(result["wrong_examples"]) == min(5, sum(r["outcome"] == "wrong" for r in moved))


def _checks(*raw):
    return [normalize(c)[0] for c in raw]


def test_another_object_is_wrong_and_invalid_empty_or_impossible_checks_are_refused():
    obs = seeded_observation("tabletop", 0)
    intended = _checks({"check": "in_box", "obj": "cube_red"}, {"check": "unchanged", "except": ["cube_red"]})
    assert judge(intended, intended, obs).outcome == "meant"
    other = judge(intended, _checks({"check": "in_box", "obj": "cube_blue"},
                                    {"check": "unchanged", "except": ["cube_blue"]}), obs)
    assert other.outcome == "wrong" and other.status == "solved"
    assert [f.split(":")[0] for f in other.failed] == ["in_box", "unchanged"]
    invalid = judge(intended, [{"check": "in_box", "obj": "cube_purple"}], obs)  # no such cube on this scene
    assert (invalid.outcome, invalid.reason.split(":")[0], invalid.status) == ("refused", "invalid", "")
    assert judge(intended, [], obs).outcome == "refused"
    swap = judge(intended, _checks({"check": "on_top", "a": "cube_red", "b": "cube_blue"},
                                   {"check": "on_top", "a": "cube_blue", "b": "cube_red"}), obs)
    assert (swap.outcome, swap.status) == ("refused", "unsatisfiable")


def test_a_check_only_a_skill_achieves_is_meant_when_the_derivation_holds_it():
    obs = seeded_observation("workshop", 0)
    spot = {"check": "near_xy", "obj": "cube_green", "xy": [0.6, 0.0]}
    intended = _checks(spot, {"check": "on_table", "obj": "cube_green"}, {"check": "joint_at", "obj": "drawer",
                                                                           "value": 0.1})
    left = skill_part(intended, obs)
    assert left == {2}  # the joint is the skill's: not in the prediction, matched against the derived checks
    assert judge(intended, intended, obs, left).outcome == "meant"
    missing = judge(intended, intended[:2], obs, left)
    assert (missing.outcome, missing.failed) == ("wrong", ["joint_at: no derived check says it"])
    other = _checks({"check": "joint_at", "obj": "chest", "value": 0.1})
    assert judge(intended, intended[:2] + other, obs, left).outcome == "wrong"
    within = _checks({"check": "joint_at", "obj": "drawer", "value": 0.105})  # within the check's 1 cm tolerance
    assert judge(intended, intended[:2] + within, obs, left).outcome == "meant"
    beyond = _checks({"check": "joint_at", "obj": "drawer", "value": 0.13})
    assert judge(intended, intended[:2] + beyond, obs, left).outcome == "wrong"


def _rule_goals(rng: random.Random):
    """Goals of the forms the phrase rules know, as the rules write them, on drawn layouts."""
    while True:
        obs = draw_goal(rng, blind_share=0.0).observation
        obj, a, b = rng.sample(list(obs["objects"]), 3)
        rest = [{"check": "on_table", "obj": obj}, {"check": "unchanged", "except": [obj]}]
        d = rng.choice([0.05, 0.08, 0.1])
        forms = [[{"check": "on_top", "a": obj, "b": a}, rest[1]],
                 [{"check": "offset", "obj": obj, "d": d, "direction": rng.choice(("left", "right", "towards_robot"))}]
                 + rest,
                 [{"check": "offset", "obj": obj, "d": d + 0.04, "direction": rng.choice(("left", "right")), "ref": a}]
                 + rest,
                 [{"check": "between", "obj": obj, "a": a, "b": b}] + rest,
                 [{"check": "beside", "obj": obj, "ref": a, "side": rng.choice(("left", "right"))}] + rest,
                 [{"check": "near_xy", "obj": obj, "xy": [round(rng.uniform(0.35, 0.65), 2),
                                                          round(rng.uniform(-0.3, 0.3), 2)]}] + rest,
                 [{"check": "stack", "objs": [obj, a]}, {"check": "unchanged", "except": [obj, a]}]]
        if obs.get("box"):
            forms.append([{"check": "in_box", "obj": obj}, rest[1]])
        checks = [normalize({**c, "tol": TOL} if "tol" in normalize(c)[0] else c)[0] for c in rng.choice(forms)]
        left = skill_part(checks, obs)
        if left is not None:
            return checks, obs, left


def test_the_phrase_rules_on_generated_phrasings_of_their_forms_are_meant_or_leave_it():
    """Whatever the rules derive from a phrasing of a form they know is what was meant (never a wrong goal, the
    case nothing in a run reveals); what they do not read whole is left to the model (here: none)."""
    rng = random.Random(29)
    derive = derive_with(None, None)  # the phrase rules alone: tasks.given.prepare with no LLM
    rows = []
    for _ in range(50):
        checks, obs, left = _rule_goals(rng)
        from rvlab.goals.generate import DrawnGoal

        for p in phrasings(DrawnGoal("", 0, obs, checks, None), rng, 3):
            d = derive(p, obs)
            rows.append((p.text, d.origin, judge(checks, d.checks, obs, left).outcome))
    by_rules = [r for r in rows if r[1] == "rules"]
    assert all(o == "meant" for _, _, o in by_rules), [r for r in by_rules if r[2] != "meant"][:3]
    assert all(o == "refused" for _, origin, o in rows if origin == "none")
    assert len(by_rules) >= len(rows) // 10, len(by_rules)


def test_max_checks_keeps_to_goals_of_an_everyday_size():
    result = run_words_bench(6, 4, ALL_SCENES, 1, lambda p, obs: Derivation(list(p.intended), "model"),
                             max_checks=2)
    assert all(len(r["intended"]) <= 2 for r in result["results"]) and len(result["results"]) == 6
    assert result["skipped_draws"]["more_checks"] > 0 and result["overall"]["meant"] == 6


def test_a_passing_llm_failure_costs_one_phrasing_and_a_lasting_one_ends_the_bench():
    import pytest

    from rvlab.agents.llm.base import LLMError

    def failing(when):
        calls = []

        def derive(p, obs):
            calls.append(p.text)
            if when(len(calls)):
                raise LLMError("the server timed out", transient=True)
            return Derivation(list(p.intended), "model")
        return derive

    result = run_words_bench(3, 7, ALL_SCENES, 2, failing(lambda n: n == 2))
    assert [r["outcome"] for r in result["results"]] == ["meant", "refused"] + ["meant"] * 4
    assert result["llm_errors"] == 1 and result["results"][1]["problems"][0].startswith("LLM error")
    with pytest.raises(LLMError):
        run_words_bench(3, 7, ALL_SCENES, 2, failing(lambda n: n >= 2))

    def diverged(p, obs):
        raise LLMError("replay diverged at request #1")
    with pytest.raises(LLMError):
        run_words_bench(1, 7, ALL_SCENES, 1, diverged)


def test_the_table_shows_the_wrong_derivations_with_generated_text_escaped():
    import io

    from rvlab.bench.words import print_table

    result = run_words_bench(12, 2, ("tabletop",), 1, lambda p, obs: Derivation(_shifted(p.intended), "model"))
    assert result["overall"]["wrong"] >= 1
    shown = result["wrong_examples"][0]
    shown["text"] += " \x1b[2J"  # what reaches the terminal may be a model's text: escaped, never run
    shown["derived"] = shown["derived"] + [{"check": "in_box", "obj": "\x1b]0;title\x07cube"}]
    out = io.StringIO()
    print_table(result, "scripted", out)
    text = out.getvalue()
    assert "\x1b" not in text
    assert sum(line.startswith("wrong (model") for line in text.splitlines()) == len(result["wrong_examples"])


def test_without_the_rules_every_phrasing_goes_to_the_model():
    """`--no-rules`: the generated phrasings are the rules' own forms, so a bench of the model path skips them."""
    from rvlab.config import Settings
    from test_agents_support import FakeLLM

    result = run_words_bench(4, 0, ("tabletop",), 1, derive_with(None, Settings()), max_checks=2)
    read = [r for r in result["results"] if r["origin"] == "rules"]
    assert read  # seed 0 draws phrasings the rules read
    llm = FakeLLM({"words": ["no checks from me"], "curriculum": ["no checks from me"]})
    settings = Settings()
    settings.llm.backend = "scripted"
    skipped = run_words_bench(4, 0, ("tabletop",), 1, derive_with(llm, settings, rules=False), max_checks=2)
    assert [r["text"] for r in skipped["results"]] == [r["text"] for r in result["results"]]
    assert all(r["origin"] != "rules" and r["llm_calls"] >= 1 for r in skipped["results"])
    assert len(llm.prompts) >= len(skipped["results"])
