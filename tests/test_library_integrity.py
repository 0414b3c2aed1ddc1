"""A library shared between processes and damaged on disk: runs check its lock before the first task (wait or
exit 2), a verified skill that cannot be stored fails the run and stays in the run directory with the command
that adds it, every read checks the code against its sidecar's sha256, and `skills doctor` restores damaged
code from the run that produced it or from an export. Runs use the scripted backend (`--llm scripted`), the
labelled offline stand-in: these are plumbing tests, not evidence of learning."""

from __future__ import annotations

import hashlib
import json
import os
import select
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from inprocess import run_rvlab

from rvlab.library.errors import SkillDamaged
from rvlab.library.store import SkillLibrary
from rvlab.loop.recorder import read_jsonl


@dataclass(frozen=True)
class Ran:
    returncode: int
    stdout: str
    stderr: str


def rvlab(*args: str, home: Path, env: dict[str, str] | None = None) -> Ran:
    """rvlab in this process (tests/inprocess.run_rvlab: no second torch import and model load per run)."""
    return Ran(*run_rvlab([*args, "--home", str(home)], env))


def auto(home: Path, *args: str, env: dict[str, str] | None = None) -> Ran:
    return rvlab("--auto", "--llm", "scripted", "--json", *args, home=home, env=env)


def auto_process(home: Path, *args: str) -> subprocess.CompletedProcess:
    """A run in a process of its own: for the library lock, which another process holds."""
    return subprocess.run([sys.executable, "-m", "rvlab", "--auto", "--llm", "scripted", "--json", *args, "--home",
                           str(home)], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def learned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A home after a two-task scripted run: two learned skills, their run directory, the index built."""
    home = tmp_path_factory.mktemp("learned") / "home"
    out = auto(home, "--tasks", "2")
    assert out.returncode == 0, out.stderr[-3000:]
    return home


@pytest.fixture
def home(tmp_path: Path, learned: Path) -> Path:
    shutil.copytree(learned, tmp_path / "home")
    return tmp_path / "home"


def learned_skill(home: Path) -> tuple[str, Path, dict]:
    """(name, code path, sidecar) of the first learned skill."""
    for sidecar in sorted((home / "library" / "skills").glob("*/v1.json")):
        data = json.loads(sidecar.read_text())
        if data["provenance"]["source"] == "learned":
            return data["name"], sidecar.with_suffix(".py"), data
    raise AssertionError("no learned skill")


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ---- integrity: every read checks the sha256 ---------------------------------------------------------------


def test_damaged_code_is_reported_and_never_served(home: Path) -> None:
    name, code, sidecar = learned_skill(home)
    code.write_text(code.read_text()[:40])  # truncated: what a full disk or a crash mid-copy leaves
    lib = SkillLibrary(home / "library")
    try:
        assert name not in [r.name for r in lib.list()] and name not in lib
        assert lib.source(name) is None
        with pytest.raises(SkillDamaged, match="does not match the sha256 its sidecar recorded"):
            lib.get(f"{name}@1")
        assert name not in [h.name for h in lib.search(sidecar["description"], k=10)]
        assert any("skills doctor" in p and name in p for p in lib.problems)
    finally:
        lib.close()
    listing = rvlab("skills", "list", "--json", home=home)
    assert name not in {s["name"] for s in json.loads(listing.stdout)["skills"]}
    assert f"rvlab: warning: {name}@1:" in listing.stderr


def test_doctor_restores_damaged_code_from_the_run_that_made_it(home: Path) -> None:
    name, code, sidecar = learned_skill(home)
    before = code.read_bytes()
    code.write_bytes(b"")  # emptied
    out = rvlab("skills", "doctor", "--json", home=home)
    assert out.returncode == 0, out.stdout + out.stderr
    report = json.loads(out.stdout)
    (restored,) = [f for f in report["findings"] if f["kind"] == "code_restored"]
    assert "attempts" in restored["action"] and "skill.py" in restored["action"] and report["healthy"]
    assert code.read_bytes() == before and sha(code) == sidecar["provenance"]["sha256"]
    assert SkillLibrary(home / "library").get(name).ref == f"{name}@1"


def test_doctor_restores_from_the_planners_code_when_the_run_kept_no_stored_copy(home: Path) -> None:
    # runs from before the loop kept skill.py have only code.py, whose SKILL_METADATA the store rewrote
    name, code, sidecar = learned_skill(home)
    before = code.read_bytes()
    for kept in (home / "runs").glob("*/attempts/*/skill.py"):
        kept.unlink()
    code.write_text("def run(robot):\n    return Tr")
    out = rvlab("skills", "doctor", "--json", home=home)
    report = json.loads(out.stdout)
    (restored,) = [f for f in report["findings"] if f["kind"] == "code_restored"]
    assert "code.py (SKILL_METADATA as stored)" in restored["action"] and code.read_bytes() == before


def test_doctor_restores_from_an_export_and_says_what_it_could_not(home: Path, tmp_path: Path) -> None:
    archive = tmp_path / "backup.tar.gz"
    assert rvlab("skills", "export", str(archive), home=home).returncode == 0
    shutil.rmtree(home / "runs")  # the run directory is gone too
    name, code, sidecar = learned_skill(home)
    before = code.read_bytes()
    code.write_text("")
    alone = rvlab("skills", "doctor", "--json", home=home)
    assert alone.returncode == 1  # nothing to restore from: said, and not called healthy
    report = json.loads(alone.stdout)
    (unread,) = [f for f in report["findings"] if f["kind"] == "code_unreadable"]
    assert not unread["repaired"] and "could not restore it: no copy with sha256" in unread["action"]
    assert "give doctor --from ARCHIVE" in unread["action"] and not report["healthy"]
    # the damaged file went to quarantine; put it back to see the export restore it
    (moved,) = list((home / "library" / "quarantine").rglob(f"{name}/v1.py"))
    shutil.copy(moved, code)
    shutil.copy(moved.with_suffix(".json"), code.with_suffix(".json"))
    out = rvlab("skills", "doctor", "--from", str(archive), "--json", home=home)
    assert out.returncode == 0, out.stdout + out.stderr
    (restored,) = [f for f in json.loads(out.stdout)["findings"] if f["kind"] == "code_restored"]
    assert f"backup.tar.gz!rvlab-library/skills/{name}/v1.py" in restored["action"]
    assert code.read_bytes() == before


def test_doctor_restores_a_seed_from_the_repository(home: Path) -> None:
    code = home / "library" / "skills" / "pick_and_place_cube" / "v1.py"
    before = code.read_bytes()
    code.write_text("# nothing left\n")
    report = json.loads(rvlab("skills", "doctor", "--json", home=home).stdout)
    assert [f["kind"] for f in report["findings"]] == ["code_restored"]
    assert code.read_bytes() == before


# ---- the library lock: checked before the first task --------------------------------------------------------


def test_a_run_refuses_with_exit_2_while_another_process_holds_the_library(home: Path) -> None:
    runs_before = set((home / "runs").iterdir())
    with SkillLibrary(home / "library").hold():
        out = auto_process(home, "--tasks", "1")
    assert out.returncode == 2, out.stderr[-2000:]
    line = out.stderr.strip().splitlines()[-1]
    assert line.startswith("rvlab: error: the skill library at") and "in use by another rvlab process" in line
    assert "library.lock_wait_s" in line and "Traceback" not in out.stderr and out.stdout == ""
    assert set((home / "runs").iterdir()) == runs_before  # refused before a run directory was made


def test_a_run_waits_for_the_library_when_asked_to(home: Path) -> None:
    lib = SkillLibrary(home / "library").hold()
    proc = subprocess.Popen([sys.executable, "-m", "rvlab", "--auto", "--llm", "scripted", "--tasks", "1", "--json",
                             "--home", str(home)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "RVLAB_LIBRARY__LOCK_WAIT_S": "300"})
    try:
        assert proc.stderr is not None
        ready, _, _ = select.select([proc.stderr], [], [], 300)  # generous; only guards against a hang
        assert ready, "the waiting run said nothing"
        first = proc.stderr.readline()  # printed while waiting, before anything else
        assert first.startswith("waiting up to 300 s for the skill library at"), first
    finally:
        lib.close()
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr[-2000:]
    assert json.loads(stdout)["tasks"][0]["success"]


def test_two_concurrent_runs_store_every_verified_skill_or_fail_explicitly(home: Path) -> None:
    procs = [subprocess.Popen([sys.executable, "-m", "rvlab", "--auto", "--llm", "scripted", "--tasks", "2",
                               "--seed", str(seed), "--json", "--home", str(home)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for seed in (11, 12)]
    outcomes = [(p, *p.communicate(timeout=900)) for p in procs]
    lib = SkillLibrary(home / "library")
    stored = {f"{r.name}@{r.version}" for r in lib.all_records()}
    lib.close()
    finished = 0
    for proc, stdout, stderr in outcomes:
        assert proc.returncode in (0, 2), stderr[-2000:]
        if proc.returncode == 2:  # refused before its first task, in one line
            assert "in use by another rvlab process" in stderr and stdout == ""
            continue
        finished += 1
        summary = json.loads(stdout)
        assert summary["unstored"] == [] and summary["exit_code"] == 0
        for task in summary["tasks"]:
            if task["success"]:
                assert task["skill"] in stored, (task, stored)  # verified means stored
        assert "could not store" not in stderr and "library search failed" not in stderr
    assert finished >= 1


# ---- no verified skill is dropped silently ----------------------------------------------------------------


def test_a_verified_skill_that_cannot_be_stored_fails_the_run_and_is_kept(tmp_path: Path) -> None:
    home = tmp_path / "home"
    first = rvlab("skills", "list", home=home)  # creates and seeds the library
    assert first.returncode == 0, first.stderr[-2000:]
    (home / "library" / "skills" / "place_cube_at").write_text("in the way")  # the first skill's directory
    out = auto(home, "--tasks", "1")
    assert out.returncode == 1, out.stderr[-3000:]
    summary = json.loads(out.stdout)
    assert summary["tasks"][0]["success"] and summary["tasks"][0]["skill"] is None
    assert summary["exit_code"] == 1 and "could not be stored" in summary["exit_reason"]
    (line,) = summary["unstored"]
    assert line.startswith("the verified skill could not be stored (cannot create")
    assert f"error: {line}" in out.stderr and "(NOT STORED)" in out.stderr
    recorded = home / "runs" / summary["run_id"] / "summary.json"
    assert json.loads(recorded.read_text())["unstored"] == [line]
    kept = Path(line.split("its code is kept in ")[1].split(";")[0])
    assert kept.name == "skill.py" and kept.is_file()
    command = line.split("add it later with: ")[1]
    (home / "library" / "skills" / "place_cube_at").unlink()
    words = shlex.split(command)
    env = dict(w.split("=", 1) for w in words if w.startswith("RVLAB_"))
    args = [w for w in words if not w.startswith("RVLAB_")]
    assert args[:3] == ["rvlab", "skills", "add"]
    added = rvlab(*args[1:], home=home, env=env)
    assert added.returncode == 0, added.stderr[-2000:]
    assert "stored place_cube_at@1 (verified)" in added.stdout


# ---- a run that stopped on an LLM error, and the exit code when nothing succeeded --------------------------


def test_a_run_stopped_by_an_llm_error_still_writes_its_summary_and_run_finished(tmp_path: Path) -> None:
    from fake_ollama import FakeOllama, Reply

    home = tmp_path / "home"
    with FakeOllama() as fake:
        fake.default = Reply(status=400, error="this model refuses")
        out = rvlab("--auto", "--llm", "ollama", "--tasks", "2", "--json", home=home,
                    env={"OLLAMA_HOST": fake.url})
    assert out.returncode == 1, out.stderr[-2000:]
    assert "rvlab: error:" in out.stderr and "this model refuses" in out.stderr and "Traceback" not in out.stderr
    summary = json.loads(out.stdout)
    assert summary["exit_code"] == 1 and summary["stopped"].startswith("LLM error:")
    (run_dir,) = list((home / "runs").iterdir())
    recorded = json.loads((run_dir / "summary.json").read_text())
    assert recorded["stopped"].startswith("LLM error:") and "this model refuses" in recorded["stopped"]
    finished = [e for e in read_jsonl(run_dir / "events.jsonl") if e["kind"] == "run_finished"]
    assert len(finished) == 1 and finished[0]["summary"]["stopped"] == recorded["stopped"]


def test_a_run_in_which_no_task_succeeded_exits_3(tmp_path: Path) -> None:
    out = auto(tmp_path / "home", "--tasks", "1", "--retries", "1",
               env={"RVLAB_LLM__SCRIPTED_FAULTS": "bug_first"})
    assert out.returncode == 3, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    assert summary["exit_code"] == 3 and summary["exit_reason"] == "no task succeeded (1 task(s))"
    assert out.stderr.strip().splitlines()[-1] == "rvlab: no task succeeded (1 task(s))"
