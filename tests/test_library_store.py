"""The file store: versions, pinning, resolution, provenance, atomic writes, seeding, bad directories.

File-level behaviour only (`index=False`), so no model or Qdrant is needed here; see test_library_index.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from rvlab.library import atomic, dirlayout
from rvlab.library.errors import InvalidSkill, LibraryError, LibraryUnreadable, SkillNotFound
from rvlab.library.records import Provenance, Verification
from rvlab.library.store import SkillLibrary, parse_ref

FIXTURE_SKILLS = Path(__file__).parent / "fixtures" / "library" / "skills"


def skill(name: str, description: str = "Does a thing.", tags=("t",), body: str = "return True",
          args: str = "") -> str:
    return (f"SKILL_METADATA = {{'name': {name!r}, 'description': {description!r}, 'tags': {list(tags)!r}}}\n\n"
            f"def run(robot{', ' + args if args else ''}):\n    {body}\n")


@pytest.fixture
def lib(tmp_path: Path) -> SkillLibrary:
    return SkillLibrary(tmp_path / "lib", seed_dir=None)


def test_new_library_layout(lib: SkillLibrary) -> None:
    assert lib.created
    manifest = json.loads((lib.root / "library.json").read_text())
    assert manifest["format"] == 1 and len(manifest["id"]) == 32
    assert (lib.root / "skills").is_dir()
    assert lib.names() == [] and lib.list() == []


def test_add_writes_code_and_sidecar(lib: SkillLibrary) -> None:
    src = skill("lift", "Lift it.", args="height=0.2, name='cube_red'")
    prov = Provenance(source="learned", task="lift the cube", verdict="success", confidence=0.9,
                      checks=[{"check": "lifted", "ok": True}], scene="tabletop", seed=3, model="m", backend="b")
    rec = lib.add(src, prov, index=False)
    assert rec.ref == "lift@1" and rec.status == "verified"
    code = lib.root / "skills" / "lift" / "v1.py"
    assert code.read_text() == src
    data = json.loads((lib.root / "skills" / "lift" / "v1.json").read_text())
    assert data["name"] == "lift" and data["version"] == 1 and data["description"] == "Lift it."
    assert data["kwargs"] == [{"name": "height", "required": False, "default": 0.2},
                              {"name": "name", "required": False, "default": "cube_red"}]
    p = data["provenance"]
    assert (p["source"], p["task"], p["verdict"], p["confidence"], p["scene"], p["seed"], p["model"],
            p["backend"]) == ("learned", "lift the cube", "success", 0.9, "tabletop", 3, "m", "b")
    assert p["checks"] == [{"check": "lifted", "ok": True}] and p["sha256"] and p["timestamp"] > 0
    assert data["uses"] == 0 and data["successes"] == 0 and data["last_verified"]["ok"] is True
    assert prov.sha256 == ""  # the caller's provenance object is not modified
    assert not list(code.parent.glob(atomic.TMP_PREFIX + "*"))


def test_damaged_lists_each_version_that_is_not_served(lib: SkillLibrary) -> None:
    for name in ("lift", "push", "spin", "wave"):
        lib.add(skill(name), index=False)
    assert lib.damaged() == []
    (lib.root / "skills" / "lift" / "v1.py").write_text(skill("lift")[:30])  # truncated
    (lib.root / "skills" / "push" / "v1.py").unlink()  # gone, its sidecar left
    (lib.root / "skills" / "spin" / "v1.py").write_bytes(b"\xff\xfe")  # not text
    lines = lib.damaged()
    assert [line.split(":")[0] for line in lines] == ["lift@1", "push@1", "spin@1"]
    assert all("rvlab skills doctor" in line for line in lines)


def test_relearning_bumps_the_version_and_pins_work(lib: SkillLibrary) -> None:
    v1 = lib.add(skill("lift", "Lift v1."), index=False)
    v2 = lib.add(skill("lift", "Lift v2.", body="return 2"), index=False)
    assert (v1.version, v2.version) == (1, 2)
    assert lib.versions("lift") == [1, 2]
    assert lib.get("lift").version == 2
    assert lib.get("lift@1").description == "Lift v1."
    assert lib.get("lift@v1").version == 1 and lib.get("lift", 1).version == 1
    assert "return 2" in lib.source("lift") and "return True" in lib.source("lift@1")
    assert lib.source("lift@3") is None and lib.source("nothing") is None


def test_duplicate_code_is_not_stored_twice(lib: SkillLibrary) -> None:
    src = skill("lift")
    first = lib.add(src, index=False, verified=None)
    again = lib.add(src, index=False)  # same name, same code: same version, verification recorded
    assert again.version == first.version == 1 and lib.versions("lift") == [1]
    assert lib.get("lift@1").status == "verified"
    other = lib.add(skill("lift", body="return 1"), index=False)
    assert other.version == 2


def test_resolution_prefers_the_latest_verified_version(lib: SkillLibrary) -> None:
    lib.add(skill("steady", body="return 1"), index=False)  # verified
    lib.add(skill("steady", body="return 2"), index=False, verified=None)  # never verified
    assert lib.get("steady").version == 1
    lib.add(skill("steady", body="return 3"), index=False)
    assert lib.get("steady").version == 3
    lib.record_verification("steady", 3, Verification(time=1.0, ok=False, ended="raised", error="boom"), index=False)
    assert lib.get("steady").version == 1  # v3 regressed: the latest verified one is v1 again
    assert lib.get("steady@3").status == "failed"


def test_skill_source_protocol(lib: SkillLibrary) -> None:
    lib.add(skill("alpha"), index=False)
    lib.add(skill("beta"), index=False)
    assert lib.names() == ["alpha", "beta"]
    assert "def run" in lib.source("alpha")
    assert "alpha" in lib and "zzz" not in lib and len(lib) == 2


def test_unknown_names_and_versions(lib: SkillLibrary) -> None:
    lib.add(skill("approach_object"), index=False)
    with pytest.raises(SkillNotFound, match="did you mean approach_object"):
        lib.get("approach_objekt")
    with pytest.raises(SkillNotFound, match="stored versions: approach_object@1"):
        lib.get("approach_object@4")
    for bad in ("a b", "x@", "x@0", "x@two", "../etc"):
        with pytest.raises(SkillNotFound):
            parse_ref(bad)


def test_invalid_code_is_refused(lib: SkillLibrary) -> None:
    with pytest.raises(InvalidSkill, match="no SKILL_METADATA"):
        lib.add("def run(robot):\n    return True\n", index=False)
    assert lib.names() == []


def test_record_use_counts(lib: SkillLibrary) -> None:
    lib.add(skill("alpha"), index=False)
    lib.record_use("alpha", ok=True)
    lib.record_use("alpha", ok=False)
    rec = lib.get("alpha")
    assert (rec.uses, rec.successes) == (2, 1)
    assert lib.record_use("missing", ok=True) is None  # never raises into the loop
    assert any("missing" in p for p in lib.problems)


def test_remove_moves_files_to_trash(lib: SkillLibrary) -> None:
    lib.add(skill("alpha", body="return 1"), index=False)
    lib.add(skill("alpha", body="return 2"), index=False)
    assert [r.ref for r in lib.remove("alpha@1", index=False)] == ["alpha@1"]
    assert lib.versions("alpha") == [2]
    assert [r.ref for r in lib.remove("alpha", index=False)] == ["alpha@2"]
    assert lib.names() == [] and not (lib.root / "skills" / "alpha").exists()
    trashed = sorted(p.name for p in (lib.root / "trash").rglob("v*.*"))
    assert trashed == ["v1.json", "v1.py", "v2.json", "v2.py"]
    with pytest.raises(SkillNotFound):
        lib.remove("alpha", index=False)


def test_crash_during_sidecar_write_keeps_the_old_one(lib: SkillLibrary, monkeypatch) -> None:
    lib.add(skill("alpha"), index=False)
    sidecar = lib.root / "skills" / "alpha" / "v1.json"
    before = sidecar.read_bytes()

    def crash(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", crash)
    with pytest.raises(LibraryError, match="No space left"):
        lib.record_verification("alpha", 1, Verification(time=2.0, ok=False), index=False)
    monkeypatch.undo()
    assert sidecar.read_bytes() == before
    assert not list(sidecar.parent.glob(atomic.TMP_PREFIX + "*"))  # the temp file was cleaned up


def test_concurrent_writers_never_overwrite_a_version(lib: SkillLibrary) -> None:
    """Version numbers are claimed with an exclusive create: a stale count cannot clobber a file."""
    path = dirlayout.code_path(lib.root, "alpha", 1)
    path.parent.mkdir(parents=True)
    assert atomic.atomic_create_bytes(path, b"first")
    assert not atomic.atomic_create_bytes(path, b"second")
    assert path.read_bytes() == b"first"


def test_damaged_or_missing_sidecar_still_lists_the_skill(lib: SkillLibrary) -> None:
    lib.add(skill("alpha", "Alpha."), index=False)
    lib.add(skill("beta", "Beta."), index=False)
    (lib.root / "skills" / "alpha" / "v1.json").write_text("{ not json")
    (lib.root / "skills" / "beta" / "v1.json").unlink()
    recs = {r.name: r for r in lib.list()}
    assert recs["alpha"].description == "Alpha." and recs["alpha"].provenance.source == "recovered"
    assert recs["beta"].description == "Beta."
    assert any("not readable JSON" in p for p in lib.problems) and any("sidecar missing" in p for p in lib.problems)
    assert "def run" in lib.source("alpha")


def test_sidecar_without_code_is_not_a_version(lib: SkillLibrary) -> None:
    lib.add(skill("alpha"), index=False)
    shutil.copy(lib.root / "skills" / "alpha" / "v1.json", lib.root / "skills" / "alpha" / "v2.json")
    assert lib.versions("alpha") == [1]
    (lib.root / "skills" / "alpha" / "v1.py").unlink()  # the code file is gone
    assert lib.names() == [] and lib.source("alpha") is None
    with pytest.raises(SkillNotFound):
        lib.get("alpha")


def test_unreadable_code_file_is_reported_not_fatal(lib: SkillLibrary) -> None:
    lib.add(skill("alpha"), index=False)
    lib.add(skill("beta"), index=False)
    (lib.root / "skills" / "alpha" / "v1.json").unlink()
    (lib.root / "skills" / "alpha" / "v1.py").write_bytes(b"\xff\xfe garbage")
    assert [r.name for r in lib.list()] == ["beta"]
    assert any("cannot read" in p for p in lib.problems)


def test_library_path_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "lib"
    f.write_text("x")
    with pytest.raises(LibraryUnreadable, match="not a directory"):
        SkillLibrary(f)


def test_refuses_a_non_library_directory(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("my files")
    with pytest.raises(LibraryUnreadable, match="not an rvlab skill library"):
        SkillLibrary(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]  # nothing was written


def test_unreadable_library_directory(tmp_path: Path, monkeypatch) -> None:
    root = tmp_path / "lib"
    SkillLibrary(root, seed_dir=None)
    real_iterdir = Path.iterdir

    def denied(self):
        if self == root:
            raise PermissionError(13, "Permission denied", str(self))
        return real_iterdir(self)

    monkeypatch.setattr(Path, "iterdir", denied)
    with pytest.raises(LibraryUnreadable, match=f"cannot read the library directory {root}: permission denied"):
        SkillLibrary(root)


@pytest.mark.skipif(os.geteuid() == 0, reason="root can read any directory")
def test_unreadable_library_directory_real_permissions(tmp_path: Path) -> None:
    root = tmp_path / "lib"
    SkillLibrary(root, seed_dir=None)
    root.chmod(0)
    try:
        with pytest.raises(LibraryUnreadable):
            SkillLibrary(root)
    finally:
        root.chmod(0o755)


def test_uncreatable_library_directory(tmp_path: Path, monkeypatch) -> None:
    def denied(self, *a, **kw):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "mkdir", denied)
    with pytest.raises(LibraryUnreadable, match="cannot create the library directory"):
        SkillLibrary(tmp_path / "new")


def test_damaged_manifest_is_noted_not_fatal(lib: SkillLibrary) -> None:
    lib.add(skill("alpha"), index=False)
    (lib.root / "library.json").write_text("garbage")
    again = SkillLibrary(lib.root)
    assert again.names() == ["alpha"] and any("library.json" in p for p in again.problems)


def test_new_library_is_seeded_with_copies(tmp_path: Path) -> None:
    seeds = tmp_path / "seeds"
    shutil.copytree(FIXTURE_SKILLS, seeds)
    (seeds / "_helper.py").write_text("x = 1\n")  # private files are not skills
    (seeds / "broken.py").write_text("def run(:\n")
    lib = SkillLibrary(tmp_path / "lib", seed_dir=seeds)
    expected = sorted(p.stem for p in FIXTURE_SKILLS.glob("*.py"))
    assert lib.names() == expected
    rec = lib.get("pick_and_place_cube")
    assert rec.provenance.source == "seed" and rec.status == "unverified"
    assert rec.calls == ["open_gripper_skill", "approach_object", "close_gripper_skill"]
    assert any("broken.py" in p for p in lib.problems)
    shutil.rmtree(seeds)  # self-contained: the library keeps its own copies
    assert "def run" in lib.source("pick_and_place_cube")
    # Opening an existing library never re-seeds.
    again = SkillLibrary(lib.root, seed_dir=FIXTURE_SKILLS)
    assert not again.created and again.versions("pick_and_place_cube") == [1]


def test_portable_copy(tmp_path: Path) -> None:
    lib = SkillLibrary(tmp_path / "a", seed_dir=FIXTURE_SKILLS)
    shutil.copytree(lib.root, tmp_path / "elsewhere" / "b")
    moved = SkillLibrary(tmp_path / "elsewhere" / "b")
    assert moved.names() == lib.names() and moved.library_id == lib.library_id
    assert moved.source("build_tower") == lib.source("build_tower")


def test_from_settings_uses_the_library_dir(tmp_path: Path) -> None:
    from rvlab.config import Settings

    settings = Settings(home=str(tmp_path / "home"))
    lib = SkillLibrary.from_settings(settings, seed_dir=None)
    assert lib.root == tmp_path / "home" / "library"
    settings.library.path = str(tmp_path / "elsewhere")
    assert SkillLibrary.from_settings(settings, seed_dir=None).root == tmp_path / "elsewhere"


def test_provenance_as_a_dict_like_the_loop_passes(lib: SkillLibrary) -> None:
    prov = {"source": "learned", "task": "t", "verdict": "success", "confidence": 0.8, "checks": [], "scene": "tabletop",
            "seed": None, "model": "qwen", "backend": "scripted", "extra": {"run_id": "r1", "task_description": "d"},
            "future_field": 1}
    rec = lib.add(skill("from_loop"), prov, index=False)
    data = json.loads((lib.root / "skills" / "from_loop" / "v1.json").read_text())["provenance"]
    assert data["run_id"] == "r1" and data["task_description"] == "d" and data["future_field"] == 1
    assert "extra" not in data and rec.provenance.model == "qwen"
    again = lib.get("from_loop")
    assert again.provenance.extra == {"run_id": "r1", "task_description": "d", "future_field": 1}
    lib.write_record(again)  # unknown keys survive a rewrite
    assert json.loads((lib.root / "skills" / "from_loop" / "v1.json").read_text())["provenance"] == data


def test_updating_a_damaged_sidecar_keeps_the_damaged_copy(lib: SkillLibrary) -> None:
    lib.add(skill("alpha"), index=False)
    sidecar = lib.root / "skills" / "alpha" / "v1.json"
    sidecar.write_text("{ half written")
    lib.record_use("alpha", ok=True)
    assert json.loads(sidecar.read_text())["uses"] == 1
    kept = list((lib.root / "quarantine").rglob("v1.json"))
    assert len(kept) == 1 and kept[0].read_text() == "{ half written"
