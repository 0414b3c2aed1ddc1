"""`skills add`, `skills verify` and `skills import` through the real sandbox and simulator."""

from __future__ import annotations

import json
import os
import tarfile
from pathlib import Path

import pytest

from rvlab.cli import main
from rvlab.library.store import SkillLibrary

FIXTURE_SKILLS = Path(__file__).parent / "fixtures" / "library" / "skills"
SEEDS = ("open_gripper_skill", "close_gripper_skill", "measure_gripper_opening", "move_to_position")


@pytest.fixture(autouse=True)
def isolated_settings(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("RVLAB_CONFIG", os.devnull)  # no config file
    monkeypatch.setenv("RVLAB_HOME", str(tmp_path / "home"))


@pytest.fixture
def libdir(tmp_path: Path, embedder) -> Path:
    seeds = tmp_path / "seeds"
    seeds.mkdir()
    for name in SEEDS:
        (seeds / f"{name}.py").write_text((FIXTURE_SKILLS / f"{name}.py").read_text())
    root = tmp_path / "lib"
    SkillLibrary(root, seed_dir=seeds, embedder=embedder).close()
    return root


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    return path


def skill(name: str, body: str, args: str = "", description: str = "A test skill.") -> str:
    return (f'SKILL_METADATA = {{"name": "{name}", "description": "{description}", "tags": ["test"]}}\n\n\n'
            f"def run(robot{', ' + args if args else ''}):\n" + "".join(f"    {line}\n" for line in body.splitlines()))


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_add_verifies_in_the_sandbox_and_stores(capsys, libdir: Path, tmp_path: Path, embedder) -> None:
    f = write(tmp_path, "wave", skill("open_then_report", 'skills.call("open_gripper_skill", width=0.06)\n'
                                      'w = robot.get_gripper_width()\nrobot.log("width %.3f" % w)\n'
                                      "return w > 0.05", description="Open the gripper part way and report."))
    code, out, err = cli(capsys, "skills", "add", str(f), "--json", "--library", str(libdir))
    assert code == 0, err
    data = json.loads(out)
    assert data["stored"] and data["name"] == "open_then_report" and data["version"] == 1
    assert data["verification"]["ok"] and data["verification"]["ended"] == "returned"
    lib = SkillLibrary(libdir, embedder=embedder)
    rec = lib.get("open_then_report")
    assert rec.status == "verified" and rec.provenance.source == "imported" and rec.last_verified.scene == "tabletop"
    assert rec.calls == ["open_gripper_skill"]
    assert lib.search("open the gripper part way and report", k=1)[0].name == "open_then_report"
    lib.close()
    # The same file again: nothing new.
    code, out, _ = cli(capsys, "skills", "add", str(f), "--library", str(libdir))
    assert code == 0 and "identical to open_then_report@1" in out


def test_add_refuses_code_outside_the_policy(capsys, libdir: Path, tmp_path: Path) -> None:
    f = write(tmp_path, "evil", skill("evil_skill", "import os\nreturn os.getcwd()"))
    code, out, err = cli(capsys, "skills", "add", str(f), "--json", "--library", str(libdir))
    assert code == 1 and "does not compile under the sandbox policy" in err
    assert json.loads(out)["reason"] == "policy"
    assert "evil_skill" not in SkillLibrary(libdir).names()


def test_add_refuses_code_that_fails_verification(capsys, libdir: Path, tmp_path: Path) -> None:
    f = write(tmp_path, "bad", skill("bad_skill", 'robot.get_object_position("no_such_cube")\nreturn True'))
    code, out, err = cli(capsys, "skills", "add", str(f), "--json", "--library", str(libdir))
    assert code == 1 and "failed verification (raised)" in err
    assert json.loads(out)["verification"]["ok"] is False
    f = write(tmp_path, "falsy", skill("falsy_skill", "return False"))
    code, _, err = cli(capsys, "skills", "add", str(f), "--library", str(libdir))
    assert code == 1 and "not stored" in err
    assert not {"bad_skill", "falsy_skill"} & set(SkillLibrary(libdir).names())


def test_add_with_kwargs_and_no_verify(capsys, libdir: Path, tmp_path: Path) -> None:
    f = write(tmp_path, "flag", skill("flag_skill", "return ok", args="ok=False"))
    code, _, _ = cli(capsys, "skills", "add", str(f), "--library", str(libdir))
    assert code == 1  # with the defaults it returns False
    code, out, err = cli(capsys, "skills", "add", str(f), "--kwargs", '{"ok": true}', "--library", str(libdir))
    assert code == 0 and "stored flag_skill@1 (verified)" in out, err
    f2 = write(tmp_path, "flag2", skill("flag_skill", "return not ok", args="ok=False"))
    code, out, _ = cli(capsys, "skills", "add", str(f2), "--no-verify", "--library", str(libdir))
    assert code == 0 and "flag_skill@2 (not verified" in out
    lib = SkillLibrary(libdir)
    assert lib.get("flag_skill@2").status == "unverified" and lib.get("flag_skill").version == 1


def test_verify_records_pass_and_fail(capsys, libdir: Path, tmp_path: Path, embedder) -> None:
    lib = SkillLibrary(libdir, embedder=embedder)
    lib.add(skill("fragile", 'return robot.get_gripper_width() > 0.01', description="Checks the gripper."))
    lib.add(skill("fragile", 'robot.close_gripper()\nreturn robot.get_gripper_width() > 0.01',
                  description="Checks the gripper after closing it."))  # v2: "verified" by its caller
    lib.close()
    code, out, err = cli(capsys, "skills", "verify", "fragile", "--json", "--library", str(libdir))
    data = json.loads(out)
    assert code == 1 and data["results"][0]["ref"] == "fragile@2" and data["results"][0]["ok"] is False
    assert "fragile@2: FAILED" in err
    lib = SkillLibrary(libdir, embedder=embedder)
    assert lib.get("fragile@2").status == "failed"
    assert lib.get("fragile").version == 1  # the regression is visible and retrieval falls back
    assert lib.search("checks the gripper after closing it", k=1)[0].version == 1
    lib.close()
    code, out, err = cli(capsys, "skills", "verify", "fragile@1", "--library", str(libdir))
    assert code == 0 and "1 passed, 0 failed" in out
    code, out, err = cli(capsys, "skills", "verify", "--all", "--seed", "3", "--json", "--library", str(libdir))
    results = {r["ref"]: r for r in json.loads(out)["results"]}
    assert results["measure_gripper_opening@1"]["ok"] and results["move_to_position@1"]["ok"]
    assert json.loads(out)["seed"] == 3
    assert SkillLibrary(libdir).get("move_to_position").last_verified.seed == 3


def test_import_applies_the_sandbox_policy(capsys, libdir: Path, tmp_path: Path) -> None:
    archive = tmp_path / "mixed.tar.gz"
    good = tmp_path / "good.py"
    good.write_text(skill("good_one", "return True"))
    bad = tmp_path / "bad.py"
    bad.write_text(skill("bad_one", "return open('/etc/passwd').read()"))
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(good, arcname="rvlab-library/skills/good_one/v1.py")
        tar.add(bad, arcname="rvlab-library/skills/bad_one/v1.py")
    code, out, err = cli(capsys, "skills", "import", str(archive), "--library", str(libdir))
    assert code == 1 and "imported 1 versions: good_one@1" in out and "refused" in err and "bad_one" in err
    assert "bad_one" not in SkillLibrary(libdir).names()


def test_repository_seed_skills_compile_under_the_policy() -> None:
    from rvlab.config import REPO_ROOT
    from rvlab.library.skillfile import parse_skill
    from rvlab.library.verification import policy_errors

    files = sorted((REPO_ROOT / "skills").glob("*.py"))
    if not files:
        pytest.skip("no seed skills in the repository yet")
    for path in files:
        source = path.read_text()
        assert parse_skill(source, str(path)).name == path.stem
        assert policy_errors(source) == [], path
