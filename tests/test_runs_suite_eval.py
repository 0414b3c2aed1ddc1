"""`rvlab eval --suite FILE --library seed|DIR`: every run runs the suite's tasks instead of the curriculum,
starting from the seed skills or from a copy of a library DIR (never written), and the reports compare
the two task by task.

The LLM is the scripted backend: a labelled offline stand-in, not an LLM. These tests are about the
plumbing (which tasks ran, from which library, what the report says), not about how well anything learns.
The suite's third task cannot be done by placing cubes (it asks for a cube held 30 cm up), so the
"why it failed" column has something to say.
"""

import hashlib
import json
from pathlib import Path

import pytest
from inprocess import completed, without_rvlab_settings

from rvlab.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SUITE = """\
name = "mini"
description = "Three tabletop tasks for the eval plumbing tests"
scene = "tabletop"

[[tasks]]
name = "red_cube_in_box"
description = "Put cube_red in the box."
checks = [{ check = "in_box", obj = "cube_red" }]

[[tasks]]
name = "stack_yellow_on_blue"
description = "Stack cube_yellow on top of cube_blue."
checks = [{ check = "on_top", a = "cube_yellow", b = "cube_blue" }]

[[tasks]]
name = "green_cube_lifted"
description = "Hold cube_green 30 cm above the table."
checks = [{ check = "lifted", obj = "cube_green", dz = 0.3 }]
"""
TASKS = ["red_cube_in_box", "stack_yellow_on_blue", "green_cube_lifted"]


def _tree_hash(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _eval(tmp: Path, name: str, suite: Path, library: str) -> tuple[Path, dict]:
    out_dir = tmp / name
    # the evaluation's parent in this process (tests/inprocess.py); its run is a child, as the engine starts it
    done = completed(["--home", str(tmp / "home"), "eval", "--suite", str(suite), "--library", library,
                      "--runs", "1", "--retries", "2", "--llm", "scripted", "--record", str(tmp / f"{name}.jsonl"),
                      "--out", str(out_dir), "--json"], without_rvlab_settings())
    assert done.returncode == 0, done.stderr[-3000:]
    return out_dir, json.loads(done.stdout)


def _first_planner_skills(recording: Path) -> str:
    """The 'Skills you can call' section of the first planner prompt: what the library search found."""
    for line in recording.read_text().splitlines():
        exchange = json.loads(line)
        if exchange.get("role") == "planner":
            prompt = exchange["messages"][-1]["content"]
            return prompt.split("## Skills you can call", 1)[1].split("\n## ", 1)[0]
    raise AssertionError(f"no planner exchange in {recording}")


def _learned(library: Path) -> set[str]:
    return {json.loads(p.read_text())["name"] for p in (library / "skills").glob("*/v*.json")
            if json.loads(p.read_text())["provenance"]["source"] == "learned"}


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("suite_eval")


@pytest.fixture(scope="module")
def suite(work) -> Path:
    path = work / "mini.toml"
    path.write_text(SUITE)
    return path


@pytest.fixture(scope="module")
def seed_eval(work, suite) -> tuple[Path, dict]:
    return _eval(work, "seed_eval", suite, "seed")


@pytest.fixture(scope="module")
def dir_eval(work, suite, seed_eval) -> tuple[Path, dict, Path, dict]:
    """An evaluation starting from the library the seed evaluation's run learned (and hashes of it before)."""
    library = seed_eval[0] / "run-1" / "library"
    before = _tree_hash(library)
    out_dir, data = _eval(work, "dir_eval", suite, str(library))
    return out_dir, data, library, before


def test_suite_eval_from_the_seed_skills_runs_the_suite(seed_eval, suite, work):
    out_dir, data = seed_eval
    plan = json.loads((out_dir / "eval.json").read_text())
    assert plan["suite"] == {"name": "mini", "path": str(suite.resolve())} and plan["library"] == "seed"
    command = plan["commands"][0]
    assert command[command.index("--task-file") + 1] == str(suite.resolve())
    assert (data["eval"]["suite"], data["eval"]["library"]) == (plan["suite"], "seed")

    home = out_dir / "run-1"
    for name in ("stdout.json", "stderr.log", "library/skills", "runs"):
        assert (home / name).exists(), name
    [run_dir] = [p for p in (home / "runs").iterdir() if p.is_dir()]
    summary = json.loads((home / "stdout.json").read_text())
    assert [t["name"] for t in summary["tasks"]] == TASKS  # the suite's tasks, in order, not the curriculum's
    assert summary["task_file"] == str(suite.resolve())
    assert (out_dir / "plots" / "per_task.png").read_bytes().startswith(PNG_MAGIC)

    [only] = data["sets"]
    rows = {r["name"]: r for r in only["per_task"]}
    assert list(rows) == TASKS and all(r["runs"] == 1 for r in rows.values())
    assert rows["green_cube_lifted"]["verified"] == 0 and "lifted" in next(iter(rows["green_cube_lifted"]["failures"]))
    md = (out_dir / "report.md").read_text()
    assert f"suite **mini** ({suite.resolve()}); each run's library started from seed skills only." in md
    assert "## Per task" in md and "| task | verified (runs) | mean attempts | mean tokens | why it failed |" in md
    lifted = next(line for line in md.splitlines() if line.startswith("| green_cube_lifted | 0/1 |"))
    assert "lifted" in lifted.split("|")[-2]  # why it failed: the failed check
    assert "| red_cube_in_box | " in md and str(run_dir.name) in md
    assert not _learned(home / "library") & set(_first_planner_skills(work / "seed_eval.run-1.jsonl").split())


def test_suite_eval_from_a_library_starts_each_run_from_a_copy(dir_eval, work):
    out_dir, data, library, before = dir_eval
    assert _tree_hash(library) == before  # DIR was only read
    plan = json.loads((out_dir / "eval.json").read_text())
    assert plan["library"] == str(library.resolve()) == data["eval"]["library"]

    copy = out_dir / "run-1" / "library"
    mine = _tree_hash(copy)
    for rel, digest in before.items():  # every skill of DIR: its code byte for byte, its sidecar (use counts change)
        if rel.startswith("skills/"):
            assert mine.get(rel) == digest if rel.endswith(".py") else rel in mine, rel
    learned = _learned(library)
    assert learned, "the seed evaluation stored no skill to start from"
    ids = [json.loads((lib / "library.json").read_text())["id"] for lib in (library, copy)]
    assert ids[0] != ids[1]  # its own library id: a --qdrant-url run would not write DIR's collection
    # the copy's index was built from the copied files: the first search already finds DIR's learned skills
    listed = _first_planner_skills(work / "dir_eval.run-1.jsonl")
    assert any(f"- {name}(" in listed for name in learned), listed
    md = (out_dir / "report.md").read_text()
    assert f"each run's library started from a copy of {library.resolve()} (library run-1/library)." in md
    assert "library run-1/library: " in md and "verified (task runs)" in md


def test_report_compare_shows_both_sets_per_task(seed_eval, dir_eval, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["report", str(seed_eval[0]), "--compare", str(dir_eval[0]), "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    seed, lib = data["sets"]
    assert (seed["library"], lib["library"]) == ("seed", dir_eval[1]["eval"]["library"])
    # same backend and model on both sides: the aggregate's labels say where each started
    assert [seed["label"], lib["label"]] == ["A: scripted (seed skills)",
                                             "B: scripted (library run-1/library)"]
    assert [r["name"] for r in seed["per_task"]] == [r["name"] for r in lib["per_task"]] == TASKS
    md = (out / "report.md").read_text()
    line = "seed skills: {verified}/{total} verified vs library run-1/library: ".format(**seed["per_task_verified"]) \
        + "{verified}/{total} (task runs)".format(**lib["per_task_verified"])
    assert line in md and seed["per_task_verified"]["total"] == 3
    assert "| task | verified (runs): seed skills | verified (runs): library run-1/library |" in md
    for name in TASKS:
        assert md.count(f"\n| {name} | ") == 1  # one row per task, both sets side by side in it
    assert "\n| green_cube_lifted | 0/1 | 0/1 |" in md
    assert (out / "plots" / "per_task.png").read_bytes().startswith(PNG_MAGIC)

    assert main(["report", str(seed_eval[0]), "--compare", str(dir_eval[0]), "--out", str(tmp_path / "text")]) == 0
    assert line in capsys.readouterr().out  # the terminal shows it too


def test_eval_refuses_unknown_suites_and_non_libraries(tmp_path, capsys, suite):
    out = tmp_path / "never"

    def error(*argv: str) -> str:
        assert main(list(argv)) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("rvlab: error: ") and "\n" not in err, err
        return err

    err = error("eval", "--suite", "no_such_suite", "--runs", "1", "--out", str(out))
    assert "--suite: unknown suite 'no_such_suite'; suites are: " in err
    empty = tmp_path / "empty"
    empty.mkdir()
    err = error("eval", "--suite", str(suite), "--library", str(empty), "--out", str(out))
    assert f"--library: {empty} is not a skill library" in err and "'seed'" in err
    assert list(empty.iterdir()) == []  # checking it did not turn it into a library
    err = error("--library", str(tmp_path / "missing"), "eval", "--suite", str(suite), "--out", str(out))
    assert "--library: " in err and "no such directory" in err  # before the subcommand means the same
    nowhere = tmp_path / "nowhere.toml"
    nowhere.write_text(suite.read_text().replace('scene = "tabletop"', 'scene = "nowhere"'))
    err = error("eval", "--suite", str(nowhere), "--runs", "1", "--out", str(out))
    assert "--suite: " in err and "nowhere.toml: scene: unknown scene 'nowhere'" in err  # before any run
    assert not out.exists()
