"""`skills verify` re-runs the task a skill was learned for and judges it by that task's checks: on its own
layout, and with --seeds on seeded layouts with the task re-targeted (its absolute targets keep their offset
from the moved object's start, else stay while free), a layout where that is impossible reported as not re-targetable, never as a
failure; every failure names its failed check."""

from __future__ import annotations

import json

import pytest

from rvlab.cli import main
from rvlab.tasks.reverify import NOT_RETARGETABLE, _shift, judge, retarget
from test_agents_support import moved, scene

PLACE = [{"check": "near_xy", "obj": "cube_red", "xy": [0.62, -0.25], "tol": 0.01},
         {"check": "on_table", "obj": "cube_red", "tol": 0.01},
         {"check": "unchanged", "except": ["cube_red"], "tol": 0.01}]


def test_targets_keep_their_offset_from_the_moved_objects_new_start():
    learned = scene()  # cube_red at [0.45, -0.2]
    now = moved(learned, cube_red=[0.4, -0.25, 0.025])  # the learned spot is still free; the move is the task
    checks, kwargs, retargeted = retarget(PLACE, {"target_xy": [0.62, -0.25]}, learned, now)
    assert retargeted and checks[0]["xy"] == pytest.approx([0.57, -0.30])
    assert kwargs == {"target_xy": pytest.approx([0.57, -0.30])}


def test_a_moved_target_that_is_not_valid_keeps_the_spot_while_it_is_free():
    learned = scene()
    now = moved(learned, cube_red=[0.70, 0.10, 0.025])  # the same move would leave the workspace
    checks, kwargs, retargeted = retarget(PLACE, {"target_xy": [0.62, -0.25]}, learned, now)
    assert not retargeted and checks[0]["xy"] == [0.62, -0.25] and kwargs == {"target_xy": [0.62, -0.25]}


def test_an_object_at_its_learned_start_leaves_the_task_as_it_was():
    learned = scene()
    checks, kwargs, retargeted = retarget(PLACE, {"target_xy": [0.62, -0.25]}, learned, learned)
    assert not retargeted and checks[0]["xy"] == [0.62, -0.25]


def test_a_target_where_its_object_stood_follows_the_object_to_its_new_start():
    learned = scene()  # cube_red at [0.45, -0.2]
    start = list(learned["objects"]["cube_red"]["position"][:2])
    in_place = [{"check": "turned_by", "obj": "cube_red", "angle": 1.5708, "tol": 0.1},
                {"check": "near_xy", "obj": "cube_red", "xy": start, "tol": 0.01},
                {"check": "unchanged", "except": ["cube_red"], "tol": 0.01}]
    now = moved(learned, cube_red=[0.40, -0.05, 0.025])  # its old spot still free
    checks, kwargs, retargeted = retarget(in_place, {"cube_name": "cube_red", "angle": 1.5708}, learned, now)
    assert retargeted and checks[1]["xy"] == pytest.approx([0.40, -0.05])
    assert kwargs == {"cube_name": "cube_red", "angle": 1.5708}


def test_the_skill_defaults_at_a_target_move_with_it_and_the_others_stay():
    learned = scene()  # cube_red at [0.45, -0.2]
    now = moved(learned, cube_green=[0.62, -0.25, 0.025], cube_red=[0.40, -0.05, 0.025])
    checks, kwargs, retargeted = retarget(PLACE, {"target_xy": [0.62, -0.25], "cube_name": "cube_red",
                                                  "targets": [[0.62, -0.25, 0.025], [0.5, 0.0]]}, learned, now)
    assert retargeted
    assert checks[0]["xy"] == pytest.approx([0.57, -0.10])
    assert kwargs["target_xy"] == pytest.approx([0.57, -0.10]) and kwargs["cube_name"] == "cube_red"
    assert kwargs["targets"][0] == pytest.approx([0.57, -0.10, 0.025]) and kwargs["targets"][1] == [0.5, 0.0]


def test_a_layout_where_no_target_works_is_not_retargetable_with_the_reason():
    learned = scene()
    now = moved(learned, cube_green=[0.62, -0.25, 0.025], cube_red=[0.70, 0.10, 0.025])  # shifted off the table
    reason = retarget(PLACE, {}, learned, now)
    assert isinstance(reason, str)
    assert "occupied by cube_green" in reason and "moved with cube_red" in reason and "outside the workspace" in reason


def test_shift_leaves_values_that_are_not_targets_alone():
    assert _shift({"a": 1}, [(0.1, 0.2, 0.005)], 0.1, 0.1) == {"a": 1}
    assert _shift([0.1, 0.2], [(0.1, 0.2, 0.005)], 0.05, -0.05) == pytest.approx([0.15, 0.15])
    assert _shift([True, 0.2], [(1.0, 0.2, 0.005)], 0.05, 0.0) == [True, 0.2]


class _Result:
    def __init__(self, ok, returned, pre, post, logs=(), error=None):
        self.ok, self.returned, self.pre, self.post, self.logs, self.error = ok, returned, pre, post, list(logs), error


def test_judging_names_the_failed_check_and_the_end_of_the_log():
    pre = scene()
    post = moved(pre, cube_red=[0.5, -0.25, 0.025])
    ok, reason, failed = judge(_Result(False, False, pre, post, ["a", "b", "c", "d"]), PLACE)
    assert not ok and failed and failed[0].startswith("near_xy")
    assert reason.startswith("1 of 3 checks failed (first: near_xy") and "(log: b | c | d)" in reason
    post = moved(pre, cube_red=[0.62, -0.25, 0.025])
    assert judge(_Result(True, True, pre, post), PLACE) == (True, "", [])
    ok, reason, _ = judge(_Result(False, False, pre, post), PLACE)
    assert not ok and reason.startswith("every check passed but run() returned False")


@pytest.fixture(scope="module")
def learned_home(tmp_path_factory):
    """A library the scripted stand-in learned on the first four ladder tasks (real sandbox and physics)."""
    home = tmp_path_factory.mktemp("reverify")
    assert main(["--home", str(home), "--llm", "scripted", "--auto", "--tasks", "4", "--json"]) == 0
    return home


def test_verify_reruns_learned_tasks_on_their_layout_and_retargeted_seeds(learned_home, capsys):
    capsys.readouterr()
    code = main(["--home", str(learned_home), "skills", "verify", "--all", "--seeds", "3", "--json"])
    out = capsys.readouterr()
    data = json.loads(out.out)
    learned = [r for r in data["results"] if r["judged_by"] == "checks"]
    seeds = [r for r in data["results"] if r["judged_by"] == "run()"]
    assert len(learned) == 4 and seeds  # four learned skills, the seed skills judged by run() alone
    for r in learned:
        layouts = [x["layout"] for x in r["layouts"]]
        assert layouts == ["learned", "seed 1", "seed 2", "seed 3"], layouts
        assert r["layouts"][0]["status"] == "passed", r  # each passes the task it was learned for, where it was
        for x in r["layouts"]:
            assert x["status"] in ("passed", "failed", NOT_RETARGETABLE)
            if x["status"] == "failed":
                assert x["failed_checks"] or x["reason"], x  # never a bare "run returned False"
            if x["status"] == NOT_RETARGETABLE:
                assert x["reason"]
    assert code == (1 if any(r["status"] == "failed" for r in data["results"]) else 0)
    assert f"[1/{len(data['results'])}]" in out.err
    assert data["seeds"] == [1, 2, 3]


def test_verify_records_the_outcome_and_says_so_in_text(learned_home, capsys):
    from rvlab.library.store import SkillLibrary

    capsys.readouterr()
    lib = SkillLibrary(learned_home / "library")
    name = next(r.name for r in lib.list() if r.provenance.source == "learned")
    lib.close()
    code = main(["--home", str(learned_home), "skills", "verify", name])
    out = capsys.readouterr()
    assert code == 0 and "1 passed, 0 failed, 0 not re-targetable, 0 skipped on their learned layouts" in out.out
    assert "1 of 1 layouts passed" in out.err
    lib = SkillLibrary(learned_home / "library")
    record = lib.get(name)
    assert record.last_verified.ok and record.last_verified.extra["judged_by"] == "checks"
    lib.close()


def test_verify_seeds_out_of_range_is_a_usage_error(learned_home, capsys):
    assert main(["--home", str(learned_home), "skills", "verify", "--all", "--seeds", "-1"]) == 2
    assert "--seeds must be 0..100" in capsys.readouterr().err


def test_defaults_the_model_rounded_still_move_with_their_target():
    """The 1.5B model's L-shape skill has targets=[[0.367, 0.107], ...] for a check at [0.3667, 0.1074]."""
    assert _shift([[0.367, 0.107]], [(0.3667, 0.1074, 0.005)], -0.05, 0.0) == [pytest.approx([0.317, 0.107])]
    assert _shift([[0.38, 0.107]], [(0.3667, 0.1074, 0.005)], -0.05, 0.0) == [[0.38, 0.107]]


def test_a_default_within_the_checks_tolerance_of_its_target_moves_with_it():
    """A 1.5B skill kept the example's target_xy [0.5, 0.1] for a task at [0.5, 0.11] (tolerance 0.01): it passed
    that check, so the default is that target, and on a layout where the target moves the default moves too
    (it was left behind, and every seeded layout ran the skill at the stale spot)."""
    place = [{"check": "near_xy", "obj": "cube_red", "xy": [0.62, -0.25], "tol": 0.01}] + PLACE[1:]
    learned = scene()
    now = moved(learned, cube_green=[0.62, -0.25, 0.025], cube_red=[0.40, -0.05, 0.025])
    _, kwargs, retargeted = retarget(place, {"target_xy": [0.62, -0.26]}, learned, now)
    assert retargeted and kwargs["target_xy"] == pytest.approx([0.57, -0.11])
    _, far, _ = retarget(place, {"target_xy": [0.62, -0.27]}, learned, now)  # 2 cm off: another spot
    assert far["target_xy"] == [0.62, -0.27]


def test_a_learned_task_with_a_start_is_reverified_from_that_start():
    """A close task starts from its fixture opened by the arm (rvlab.sim.start_state); re-run on the scene file's
    closed drawer, a skill that does nothing would pass its is_closed check. From the start it fails, naming it."""
    from types import SimpleNamespace

    from rvlab.agents import ladder
    from rvlab.config import Settings
    from rvlab.sim.world import World
    from rvlab.tasks.reverify import TaskReverifier

    with World("workshop") as world:
        task = ladder.task_named("close_drawer").build(world.observation())
    source = ('SKILL_METADATA = {"name": "do_nothing", "description": "Does nothing.", "tags": []}\n\n'
              "def run(robot):\n    return True\n")

    class Library:
        def read_source(self, name, version):
            return source

        def names(self):
            return []

        def source(self, name):
            return None

    def record(learned):
        prov = SimpleNamespace(scene="workshop", seed=None, extra={"learned_task": learned})
        return SimpleNamespace(name="do_nothing", version=1, ref="do_nothing@1", kwargs=[], provenance=prov,
                               kwarg_defaults=lambda: {})

    verifier = TaskReverifier(Library(), Settings())
    try:
        from_start = verifier.verify(record(task)).layouts
        without = verifier.verify(record({k: v for k, v in task.items() if k != "start"})).layouts
    finally:
        verifier.close()
    assert [r.status for r in from_start] == ["failed"] and from_start[0].failed_checks[0].startswith("is_closed")
    assert [r.status for r in without] == ["passed"]
