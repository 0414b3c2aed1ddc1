"""Regression: the real qwen2.5-coder:1.5b on the workshop scene (issue 31), recorded and replayed.

- `workshop-ladder`: the ladder's second part (drawer and lid opened and closed, a block pushed, a cube turned,
  then cubes shut in the drawer and the chest and a cube set against the pushed block), from the seed skills,
  storing what verifies; the replay stores the same skills under the same names.

- `workshop-learned` / `workshop-seed`: the held-out workshop suite (scenes/suites/workshop.toml, 16 tasks,
  `--no-store`), once from the library the ladder replay stores, once from the seed skills only; each replays to
  the same outcomes, direct reuse included, and adds no skill to its library. A task that direct reuse does
  since the recording (`direct_since_recorded` in the expected file, with why) asks the model nothing: its
  exchanges are left out of the replay and it must be done by the named skill. A task the code since changed
  in what it is asked or in its physics (`left_out_of_replay`, task -> why) cannot replay: it is left out of
  the suite replayed, with its exchanges. The sessions were recorded with every task of a scene in one reused
  world, whose physics depended on the tasks before (Bullet keeps state a restore cannot reset); each given task
  now runs in a world built for it, so a task left out changes no other, and the tasks left out for their
  physics replay again once the suite is recorded anew.

Only the model's answers are replayed; prompts, validation, the joint/push/turn moves, direct reuse, sandboxed
physics and checks all run for real, so a change to any of them that changes a prompt makes the replay diverge
(a message names the request): re-record then.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from inprocess import run_rvlab
from recording_edit import tokens_of_exchanges_for, without_exchanges_for

pytestmark = pytest.mark.long

FIXTURES = Path(__file__).parent / "fixtures" / "replay"


def _expected(stem: str) -> dict:
    return json.loads((FIXTURES / f"{stem}.expected.json").read_text(encoding="utf-8"))


def _replay(stem: str, home: Path, *args: str) -> dict:
    """The recording replayed; a session recorded in two segments (`resumed_after`: the first segment's tasks,
    with why) replays the first for those tasks, then `--resume` of its run directory replays the rest from
    `<stem>.resumed-1.jsonl` (where a resume records: runs.resume.continued_recording)."""
    expected = _expected(stem)
    total = len(expected["outcomes"])
    first = int(expected.get("resumed_after", {}).get("tasks", total))
    code, out, err = run_rvlab(["--auto", "--llm", "replay", "--replay", str(FIXTURES / f"{stem}.jsonl"), "--model",
                                "qwen2.5-coder:1.5b", "--tasks", str(first), "--json", "--home",
                                str(home), *expected.get("args", []), *args], expected["env"])
    assert code in (0, 1), err[-3000:]
    if first < total:
        (run_dir,) = (home / "runs").iterdir()
        code, out, err = run_rvlab(["--auto", "--resume", str(run_dir), "--llm", "replay", "--replay",
                                    str(FIXTURES / f"{stem}.resumed-1.jsonl"), "--tasks", str(total), "--json",
                                    "--home", str(home)], expected["env"])
        assert code in (0, 1), err[-3000:]
    summary = json.loads(out)
    assert summary["backend"] == "replay"
    return summary


def outcomes(summary: dict) -> list[list]:
    return [[t["name"], t["success"], t["attempts"], t["checks_passed"], t.get("reused") or ""]
            for t in summary["tasks"]]


@pytest.fixture(scope="module")
def ladder(tmp_path_factory) -> tuple[dict, Path]:
    home = tmp_path_factory.mktemp("workshop-ladder") / "home"
    return _replay("workshop-ladder", home), home


def test_the_workshop_ladder_replays_to_the_same_outcomes_and_stores_the_same_skills(ladder):
    summary, home = ladder
    expected = _expected("workshop-ladder")
    assert outcomes(summary) == expected["outcomes"]
    assert sorted(p.name for p in (home / "library" / "skills").iterdir()) == expected["library"]
    assert summary["tokens_total"] == expected["tokens_total"]


SUITE = Path(__file__).resolve().parents[1] / "scenes" / "suites" / "workshop.toml"


def _direct_since_recorded(expected: dict) -> dict[str, str]:
    """Task name -> the skill@version that does it with no model call since the recording (`direct_since_recorded`
    in the expected file, with why): its exchanges are left out of the replay, the rest replays as recorded."""
    return dict(expected.get("direct_since_recorded", {}).get("tasks", {}))


def _left_out_of_replay(expected: dict) -> list[str]:
    """The tasks left out of the replay because the code since changed what they are asked or how their
    physics runs (`left_out_of_replay` in the expected file, task -> why)."""
    return list(expected.get("left_out_of_replay", {}))


def _suite_of(names: list[str], work: Path, label: str) -> Path:
    """A copy of the suite file with only the named tasks' `[[tasks]]` tables (each task states its own layout
    and seed, and runs in a world built for it, so the rest run as they did); the file itself never changes."""
    import re
    import tomllib

    head, *tables = re.split(r"(?m)^(?=\[\[tasks\]\])", SUITE.read_text(encoding="utf-8"))
    kept = [t for t in tables if tomllib.loads(t)["tasks"][0]["name"] in names]
    out = work / f"workshop-{label}.toml"
    out.write_text(head + "".join(kept), encoding="utf-8")
    assert [t["name"] for t in tomllib.loads(out.read_text(encoding="utf-8"))["tasks"]] == names
    return out


def _replay_stopped_then_resumed(stem: str, home: Path, work: Path) -> tuple[dict, int]:
    """The suite run as it happened: the first recording replays up to the error that stopped it (the server's
    context was full: two runs shared it), then `--resume` of that run directory replays the rest from the
    resumed recording (`<stem>.resumed-1.jsonl`, where a resume records: runs.resume.continued_recording). When
    the task the error stopped is left out of the replay, the two recordings replay as two runs of the tasks
    before it and after it. Also the tokens of the exchanges left out for tasks done directly or left out."""
    expected = _expected(stem)
    import tomllib

    described = {t["name"]: t["description"] for t in tomllib.loads(SUITE.read_text(encoding="utf-8"))["tasks"]}
    tasks = list(described)
    out_of_replay = _left_out_of_replay(expected)
    left = [described[name] for name in [*_direct_since_recorded(expected), *out_of_replay]]
    def run(recording: Path, names: list[str], label: str) -> tuple[int, dict, str]:
        # tasks that ask the model nothing (all done by direct reuse) have no exchanges to replay: the labelled
        # stand-in backend then, which a task that did ask would answer otherwise and so fail the comparison
        asks = len(recording.read_text(encoding="utf-8").splitlines()) > 1
        backend = ["--llm", "replay", "--replay", str(recording)] if asks else ["--llm", "scripted"]
        code, out, err = run_rvlab(["--auto", *backend, "--model",
                                    "qwen2.5-coder:1.5b", "--task-file", str(_suite_of(names, work, label)),
                                    "--tasks", str(len(names) + 1), "--json", "--home", str(home),
                                    *expected.get("args", [])], expected["env"])
        return code, json.loads(out), err

    recorded = [FIXTURES / f"{stem}.jsonl", FIXTURES / f"{stem}.resumed-1.jsonl"]
    recorded = [r for r in recorded if r.exists()]
    left_out = sum(tokens_of_exchanges_for(r, left) for r in recorded)
    if "stopped_after" not in expected:  # recorded in one go
        names = [n for n in tasks if n not in out_of_replay]
        code, summary, err = run(without_exchanges_for(recorded[0], left, work / recorded[0].name), names, "all")
        assert code in (0, 1, 3) and [t["name"] for t in summary["tasks"]] == names, err[-3000:]
        return summary, left_out
    first, resumed = (without_exchanges_for(r, left, work / r.name) for r in recorded)
    stop = expected["stopped_after"]  # the index of the task the error stopped
    before = [n for n in tasks[:stop] if n not in out_of_replay]
    after = [n for n in tasks[stop + 1:] if n not in out_of_replay]

    if tasks[stop] in out_of_replay:
        runs = [run(first, before, "before"), run(resumed, after, "after")]
        for (code, summary, err), names in zip(runs, (before, after)):
            assert code in (0, 1, 3) and [t["name"] for t in summary["tasks"]] == names, err[-3000:]  # 3: none verified
        merged = dict(runs[1][1], tasks=runs[0][1]["tasks"] + runs[1][1]["tasks"],
                      tokens_total=runs[0][1]["tokens_total"] + runs[1][1]["tokens_total"])
        return merged, left_out
    code, stopped, err = run(first, [*before, tasks[stop], *after], "replayed")
    assert code != 0 and len(stopped["tasks"]) == len(before), err[-3000:]
    (run_dir,) = (home / "runs").iterdir()
    code, out, err = run_rvlab(["--auto", "--resume", str(run_dir), "--llm", "replay", "--replay",
                                str(resumed), "--json", "--home", str(home)], expected["env"])
    assert code in (0, 1), err[-3000:]
    return json.loads(out), left_out


@pytest.mark.timeout(900)
@pytest.mark.parametrize("condition", ["learned", "seed"])
def test_the_held_out_workshop_suite_replays_to_the_same_outcomes_from_each_library(condition, ladder, tmp_path):
    stem = f"workshop-{condition}"
    expected = _expected(stem)
    home = tmp_path / "home"
    if condition == "learned":
        from rvlab.runs.evaluate import copy_library

        copy_library(ladder[1] / "library", home / "library")
    before = _skills(home / "library")
    summary, left_out = _replay_stopped_then_resumed(stem, home, tmp_path)
    direct, not_replayed = _direct_since_recorded(expected), _left_out_of_replay(expected)
    assert outcomes(summary) == [[name, *rest[:-1], direct.get(name, rest[-1])] for name, *rest in expected["outcomes"]
                                 if name not in not_replayed]
    assert all(t["llm_calls"] == 0 for t in summary["tasks"] if t["name"] in direct)
    assert summary["tokens_total"] == expected["tokens_total"] - left_out
    from rvlab.sandbox.sources import seed_skills_dir

    seeds = {p.stem for p in seed_skills_dir().glob("*.py")}
    assert _skills(home / "library") - before <= seeds  # --no-store: nothing learned was added


def _skills(library: Path) -> set[str]:
    return {p.name for p in (library / "skills").iterdir()} if (library / "skills").is_dir() else set()
