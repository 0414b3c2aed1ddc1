"""The ladder's second part on a scene with fixtures, and the prompts such a scene gets.

On the workshop's default and seeded layouts every rung of the part builds a proposal whose checks validate
(the registry's and the curriculum's own validation) and are not met at the start; a close rung on a closed
fixture declares a start that the arm brings about in real physics (rvlab.sim.start_state), and its checks are
unmet there and met once the hand closed it; a push rung only where the hand itself has room. The ladder offers only the part there and never on the
tabletop. The planner's and the curriculum's prompts list the fixture methods and the articulated checks on the
workshop and none of them on the tabletop (names found in the text), and the proposal schema offers the
articulated predicates with the scene's fixtures as their only names.
"""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings, strategies as st

from rvlab.agents import curriculum, ladder, ladder_fixtures, planner
from rvlab.agents.ladder_fixtures import FIXTURE_RUNGS
from rvlab.agents.proposal import TaskProposal
from rvlab.agents.scene_schema import proposal_schema
import rvlab.goals  # noqa: F401  registers every predicate
from rvlab.goals import vocabulary as ck
from rvlab.goals.predicates import REGISTRY
from rvlab.goals.predicates_articulated import VOCABULARY
from rvlab.sim import reference_motions as rm
from rvlab.sim.robot_api import RobotAPI
from rvlab.sim.world import World

ARTICULATED = sorted(n for n, p in REGISTRY.items() if p.vocabulary == VOCABULARY)
FIXTURE_METHODS = RobotAPI.FIXTURE_METHODS
CLOSE_RUNGS = {"close_drawer": ("drawer", rm.open_drawer), "close_lid": ("lid_box", rm.open_lid)}
LAYOUTS = [None, 2, 4, 7]
"""The default layout and seeded ones; on the default, 4 and 7 the block has a clear path for both push rungs
(on 2 the block or the hand pushing it is boxed in and they rightly build nothing; see
`test_push_rungs_build_nothing_without_a_clear_path`)."""
BOTH_PUSHES = {None, 4, 7}
PUSH_RUNGS = {"push_block", "cube_against_pushed_block"}


def _observe(seed):
    with World("workshop", seed=seed) as world:
        return world.observation()


@pytest.fixture(scope="module")
def layouts():
    return {seed: _observe(seed) for seed in LAYOUTS}


def _names(obs):
    return list(obs["objects"]) + list(obs.get("articulated") or {})


def _assert_valid_and_unmet(proposal, obs):
    checks, problems = ck.validate_checks(proposal["checks"], _names(obs))
    assert problems == [] and len(checks) == len(proposal["checks"])
    task, problems = curriculum.parse_proposal(json.dumps(proposal), obs)
    assert problems == [] and task is not None and task.name == proposal["name"]
    results = ck.evaluate_all(checks, obs, obs)
    goal = [r for c, r in zip(checks, results) if ck.PREDICATES[c["check"]].goal]
    assert goal and not all(r.passed for r in goal), [r.detail for r in results]


@pytest.mark.parametrize("seed", LAYOUTS)
def test_every_rung_builds_valid_checks_not_met_at_the_start_a_close_rung_with_its_start(layouts, seed):
    obs = layouts[seed]
    built = {}
    for name in ladder.FIXTURE_PART:
        proposal = ladder.task_named(name).build(obs)
        if name in PUSH_RUNGS and seed not in BOTH_PUSHES and proposal is None:
            continue
        assert proposal is not None, name
        if name in CLOSE_RUNGS:  # the fixture is closed here: the rung starts from it opened by the arm
            kind, _ = CLOSE_RUNGS[name]
            assert proposal["start"] == {"open": [ladder_fixtures.fixtures_of(obs, kind)[0]]}
            continue
        assert "start" not in proposal
        _assert_valid_and_unmet(proposal, obs)
        built[name] = {c["check"] for c in proposal["checks"]}
    assert built["open_drawer"] >= {"is_open"} and built["turn_cube"] >= {"turned_by"}
    assert built["cube_shut_in_drawer"] >= {"in_container"} and built["cube_shut_in_lid_box"] >= {"in_container"}
    if seed in BOTH_PUSHES:
        assert built["cube_against_pushed_block"] >= {"near_xy", "beside"}


@pytest.mark.parametrize("rung", sorted(CLOSE_RUNGS))
def test_a_close_rung_starts_from_its_fixture_opened_by_the_arm_and_the_hand_can_close_it(rung):
    """The start is brought about through the robot API (nothing sets a joint), every reset of the task goes
    back to it, its checks are unmet there and pass once the reference motion closed the fixture; clearing the
    start, a reset is the scene file's closed state again."""
    from rvlab.sim.start_state import bring_about

    kind, _ = CLOSE_RUNGS[rung]
    close_it = {"drawer": rm.close_drawer, "lid_box": rm.close_lid}[kind]
    with World("workshop") as world:
        proposal = ladder.task_named(rung).build(world.observation())
        name = proposal["start"]["open"][0]
        reached = bring_about(world, proposal["start"])
        assert reached[name] > 0.5
        world.reset()
        start = world.observation()
        assert start["articulated"][name]["open_fraction"] == pytest.approx(reached[name], abs=0.02)
        assert start["holding"] is None
        _assert_valid_and_unmet(proposal, start)
        assert close_it(RobotAPI(world), name).ok
        checks, _ = ck.validate_checks(proposal["checks"], _names(start))
        assert all(r.passed for r in ck.evaluate_all(checks, start, world.observation()))
        world.clear_start()
        world.reset()
        assert world.observation()["articulated"][name]["open_fraction"] < 0.01


def test_a_start_naming_no_fixture_is_refused_in_one_line():
    from rvlab.sim.start_state import parse_start, start_problems

    obs = _observe(None)
    assert start_problems({"open": ["drawer"]}, obs) == []
    assert start_problems({"open": ["cupboard"]}, obs) == [
        "start.open: 'cupboard' is no drawer or lidded box of this scene; they are drawer, chest"]
    with pytest.raises(ValueError, match="start.shut is not a starting setup; allowed: open"):
        parse_start({"shut": ["drawer"]})
    proposal = ladder.task_named("close_drawer").build(obs)
    assert TaskProposal.from_dict(proposal).to_dict()["start"] == {"open": ["drawer"]}
    assert "start" not in TaskProposal.from_dict(ladder.task_named("open_drawer").build(obs)).to_dict()


@pytest.mark.parametrize("rung", sorted(CLOSE_RUNGS))
def test_a_close_rung_builds_once_the_hand_opened_the_fixture(rung):
    kind, open_it = CLOSE_RUNGS[rung]
    with World("workshop") as world:
        api = RobotAPI(world)
        name = next(n for n, f in world.observation()["articulated"].items() if f["kind"] == kind)
        assert open_it(api, name).open_fraction > 0.3
        obs = world.observation()
    proposal = ladder.task_named(rung).build(obs)
    assert proposal is not None and proposal["checks"][0] == {"check": "is_closed", "obj": name}
    assert "start" not in proposal  # open already: nothing to set up
    _assert_valid_and_unmet(proposal, obs)


def test_a_cube_is_set_against_the_pushed_block_wherever_the_block_can_be_pushed():
    """On seeded layouts (no physics: the spec's observation), the composite builds wherever the push rung does,
    against a face with room for the cube; the solver plans the block's push and the cube's place, and with each
    at its planned spot every check holds."""
    from rvlab.agents.decompose import decompose
    from rvlab.goals.observe import moved_to, seeded_observation

    sides = set()
    for seed in range(1, 40):
        obs = seeded_observation("workshop", seed)
        pushed = ladder.task_named("push_block").build(obs)
        proposal = ladder.task_named("cube_against_pushed_block").build(obs)
        assert (proposal is None) == (pushed is None), seed
        if proposal is None:
            continue
        d = decompose(proposal["checks"], obs)
        (push,), (place,) = d.pushes, d.subgoals
        block_z = obs["objects"][push.obj]["position"][2]
        final = moved_to(obs, {push.obj: [*push.target_xy, block_z], place.obj: place.target})
        checks, _ = ck.validate_checks(proposal["checks"], _names(obs))
        assert all(r.passed for r in ck.evaluate_all(checks, obs, final)), seed
        sides.add(proposal["checks"][1]["side"])
    assert len(sides) >= 2  # not one face on every layout


def test_push_rungs_build_nothing_without_a_clear_path_and_the_block_is_no_cube():
    obs = _observe(1)  # the block boxed in by the fixtures and cubes
    assert ladder.task_named("push_block").build(obs) is None
    assert ladder.task_named("cube_against_pushed_block").build(obs) is None
    assert ladder.task_named("open_drawer").build(obs) is not None
    assert "block" in obs["objects"] and "block" not in ladder._cubes(obs)


def test_the_parts_order_and_no_seed_skill_for_opening_pushing_or_turning():
    assert [b.__name__ for _, _, b in FIXTURE_RUNGS] == list(ladder.FIXTURE_PART)
    assert list(ladder.FIXTURE_PART) == [t.name for t in ladder.FIXTURE_TASKS]
    assert not {t.name for t in ladder.TASKS} & set(ladder.FIXTURE_PART)  # the first part is the nine as before
    assert [name for name, _ in ladder.LADDER] == [t.name for t in ladder.TASKS]
    primitives = {"open_drawer", "close_drawer", "open_lid", "close_lid", "push_block", "turn_cube"}
    assert all(ladder.task_named(n).required_skills == () for n in primitives)
    assert all(ladder.task_named(n).difficulty > max(ladder.task_named(p).difficulty for p in primitives)
               for n in set(ladder.FIXTURE_PART) - primitives)


def _walk(obs):
    """The rungs next_rung offers, each counted as completed in turn."""
    done: list[str] = []
    while (proposal := ladder.next_rung(obs, completed=done)) is not None:
        done.append(proposal["name"])
    return done


def test_the_workshop_ladder_is_the_part_and_the_tabletop_ladder_is_the_first_part(layouts):
    obs = layouts[None]
    assert _walk(obs) == [n for n in ladder.FIXTURE_PART if ladder.task_named(n).build(obs) is not None]
    assert set(CLOSE_RUNGS) <= set(_walk(obs))
    with World("tabletop") as world:
        tabletop = _walk(world.observation())
    assert tabletop and not set(tabletop) & set(ladder.FIXTURE_PART)
    assert tabletop == [t.name for t in ladder.TASKS][:len(tabletop)]


def _mentioned(text, names):
    return sorted(n for n in names if f"{n}(" in text)


def test_the_fixture_lines_go_after_the_robot_methods_and_nowhere_else():
    prompt = "head\n- robot.a()\n- robot.b()\n- skills.call()\ntail\n"
    assert planner.with_fixture_api(prompt, "") == prompt
    assert planner.with_fixture_api(prompt, "- robot.c()\n  x").split("\n") == \
        ["head", "- robot.a()", "- robot.b()", "- robot.c()", "  x", "- skills.call()", "tail", ""]
    assert planner.with_fixture_api("no api\n", "- robot.c()") == "no api\n- robot.c()\n"


def test_planner_and_curriculum_prompts_offer_fixtures_only_on_the_workshop(layouts):
    obs = layouts[None]
    task = TaskProposal.from_dict(ladder.next_rung(obs))
    with World("tabletop") as world:
        table_obs = world.observation()
    table_task = TaskProposal.from_dict(ladder.next_rung(table_obs))
    workshop_plan, table_plan = planner.build_prompt(task, obs), planner.build_prompt(table_task, table_obs)
    assert _mentioned(workshop_plan, FIXTURE_METHODS) == sorted(FIXTURE_METHODS)
    assert _mentioned(workshop_plan, ARTICULATED) == ARTICULATED
    assert _mentioned(table_plan, FIXTURE_METHODS) == [] and _mentioned(table_plan, ARTICULATED) == []
    workshop_curriculum, table_curriculum = curriculum.build_prompt(obs), curriculum.build_prompt(table_obs)
    assert _mentioned(workshop_curriculum, ARTICULATED) == ARTICULATED
    assert _mentioned(table_curriculum, ARTICULATED) == []
    assert all(f"{n}: " in workshop_curriculum for n in obs["articulated"])  # the fixtures are in the scene text


def test_the_proposal_schema_offers_the_articulated_predicates_with_the_scenes_fixtures(layouts):
    obs = layouts[None]
    schema = proposal_schema(obs, ck.prompt_vocabulary(obs))["properties"]["checks"]["items"]["anyOf"]
    by_name = {s["properties"]["check"]["enum"][0]: s for s in schema}
    assert set(ARTICULATED) <= set(by_name)
    assert by_name["is_open"]["properties"]["obj"]["enum"] == list(obs["articulated"])
    with World("tabletop") as world:
        table_obs = world.observation()
    assert ck.prompt_vocabulary(table_obs) == ck.PROMPT_VOCABULARY


@pytest.mark.timeout(600)  # nine tasks, two of them set up by the arm first: over 240 s of wall under a loaded CPU
def test_a_scripted_ladder_run_on_the_workshop_walks_the_part_without_crashing(tmp_path):
    """The scripted stand-in cannot open a drawer (it is no evidence of learning): the run must offer the part's
    rungs in order, judge each by its checks, and store nothing the checks did not pass."""
    from rvlab.approval import AutoApproval
    from rvlab.loop import build_session
    from loop_support import Collector, loop_settings

    offered = _walk(_observe(None))
    settings = loop_settings(tmp_path, **{"loop.curriculum": "ladder", "sim.scene": "workshop", "loop.retries": 1})
    session = build_session(settings, Collector(), AutoApproval())
    try:
        summary = session.loop.run(len(offered))
    finally:
        session.close()
    tasks = summary["tasks"]
    assert [t["name"] for t in tasks] == offered and summary["stopped"] is None
    assert all(t["scene"] == "workshop" and not t["skipped"] for t in tasks)
    assert all(t["checks_passed"] == t["success"] and not t["critic_only"] for t in tasks)
    stored = {t["skill"] for t in tasks if t["skill"]}
    assert stored <= {t["skill"] for t in tasks if t["success"]}


def test_the_scene_text_reads_back_the_fixtures_so_the_scripted_curriculum_sees_them(layouts):
    from rvlab.agents import prompts

    obs = layouts[None]
    back = prompts.parse_observation_text(prompts.format_observation(obs))
    kinds = {n: f["kind"] for n, f in obs["articulated"].items()}
    assert {n: f["kind"] for n, f in back["articulated"].items()} == kinds
    for name, f in obs["articulated"].items():
        assert back["articulated"][name]["limits"] == f["limits"]
        assert max(abs(a - b) for a, b in zip(back["articulated"][name]["handle"], f["handle"])) <= 0.0005
    assert ladder.next_rung(back) == ladder.next_rung(obs)
    with World("tabletop") as world:
        assert "articulated" not in prompts.parse_observation_text(prompts.format_observation(world.observation()))


@settings(max_examples=12, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000))
def test_on_any_seeded_layout_what_a_rung_builds_is_valid_unmet_and_its_push_stays_clear(seed):
    """Seeded layouts move the cabinet, the lidded box, the block and the cubes: the open, turn and shut-in
    rungs build on every one; a push rung builds where the block has a clear path, and then its target keeps
    the block inside the workspace and off every fixture's footprint and every other object."""
    from rvlab.agents import ladder_fixtures as lf
    from rvlab.goals.table import Rect, obstacles

    obs = _observe(seed)
    always = {"open_drawer", "open_lid", "turn_cube", "cube_shut_in_drawer", "cube_shut_in_lid_box"}
    for name in ladder.FIXTURE_PART:
        proposal = ladder.task_named(name).build(obs)
        if name in always:
            assert proposal is not None, name
        if proposal is None:
            continue
        if "start" in proposal:  # a close rung: unmet from its start (checked in physics above)
            assert name in CLOSE_RUNGS and proposal["checks"][0]["check"] == "is_closed"
            continue
        _assert_valid_and_unmet(proposal, obs)
        for check in proposal["checks"]:
            if check["check"] == "near_xy" and check["obj"] in lf.pushables(obs):
                hx, hy = ck.half_extents_xy(obs["objects"][check["obj"]])
                at = Rect(check["xy"][0], check["xy"][1], hx, hy)
                assert not any(at.overlaps(r) for r in obstacles(obs, [check["obj"]]))
                assert lf.WORKSPACE_X[0] <= at.x - hx and at.x + hx <= lf.WORKSPACE_X[1]
                assert lf.WORKSPACE_Y[0] <= at.y - hy and at.y + hy <= lf.WORKSPACE_Y[1]


@settings(max_examples=8, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), step=st.sampled_from([(0.0, 0.05), (0.0, -0.05), (-0.05, 0.0), (0.05, 0.0)]))
def test_the_sub_goals_never_pick_an_object_too_wide_to_grasp(seed, step):
    """Moving the block is a push: no sub-goal picks it, and where the solver moves it a note says to push it to
    the solver's target; a cube placed in the same goal keeps its seed-call sub-goal."""
    from rvlab.agents.decompose import decompose
    from rvlab.goals.solver import solve
    from rvlab.goals.table import find_layout

    obs = _observe(seed)
    block = ladder_fixtures.pushables(obs)[0]
    x, y = obs["objects"][block]["position"][:2]
    target = [round(x + step[0], 3), round(y + step[1], 3)]
    cube = ladder._cubes(obs)[0]
    spot = find_layout(obs, [(0.0, 0.0)])
    checks = [{"check": "near_xy", "obj": block, "xy": target, "tol": 0.02}]
    if spot is not None:
        checks.append({"check": "near_xy", "obj": cube, "xy": spot[0][0], "tol": 0.01})
    normalised, problems = ck.validate_checks(checks, _names(obs))
    assert problems == []
    solution, d = solve(normalised, obs), decompose(normalised, obs)
    assert all(s.obj != block and f'"{block}"' not in s.call for s in d.subgoals)
    for move in (m for m in solution.moves if m.obj == block):
        assert any(p.obj == block and prompts_fmt(move.target) in p.text for p in d.pushes)
        assert any(p.text in d.prompt_text() for p in d.pushes)
    if any(m.obj == cube for m in solution.moves):
        assert [s.obj for s in d.subgoals] == [cube] and "pick_and_place_cube" in d.subgoals[0].call


def prompts_fmt(target):
    from rvlab.agents.subgoals import fmt

    return fmt(list(target)[:2])
