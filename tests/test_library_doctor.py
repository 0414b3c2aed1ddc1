"""`doctor`: damage in the files or drift in the index is found and repaired, and nothing is lost."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rvlab.library import dirlayout
from rvlab.library.doctor import run_doctor
from rvlab.library.index import IndexEntry
from rvlab.library.store import SkillLibrary

FIXTURE_SKILLS = Path(__file__).parent / "fixtures" / "library" / "skills"


@pytest.fixture(scope="module")
def template(tmp_path_factory, embedder) -> Path:
    """One fixture library with its index built; each test gets a copy (building costs I/O and CPU)."""
    root = tmp_path_factory.mktemp("doctor-template") / "lib"
    SkillLibrary(root, seed_dir=FIXTURE_SKILLS, embedder=embedder).close()
    library = SkillLibrary(root, embedder=embedder)
    library.search("warm")
    library.close()
    return root


@pytest.fixture
def lib(tmp_path: Path, template: Path, embedder) -> SkillLibrary:
    shutil.copytree(template, tmp_path / "lib")
    library = SkillLibrary(tmp_path / "lib", embedder=embedder)
    library.search("warm")  # open the index
    yield library
    library.close()


def kinds(report) -> list[str]:
    return sorted(f.kind for f in report.findings)


def quarantined(lib: SkillLibrary) -> dict[str, bytes]:
    q = lib.root / dirlayout.QUARANTINE_DIR
    return {str(p.relative_to(q)).split("/", 1)[1]: p.read_bytes() for p in q.rglob("*") if p.is_file()}


def test_healthy_library_has_no_findings(lib: SkillLibrary) -> None:
    report = run_doctor(lib)
    assert report.findings == [] and report.healthy
    assert report.skills == report.versions == report.indexed == len(lib.names())


def test_corrupt_sidecar_is_rebuilt_and_kept(lib: SkillLibrary) -> None:
    sidecar = lib.root / "skills" / "build_tower" / "v1.json"
    sidecar.write_text('{"name": "build_tower", "version": ')
    report = run_doctor(lib)
    assert kinds(report) == ["sidecar_damaged"] and report.healthy
    data = json.loads(sidecar.read_text())
    assert data["name"] == "build_tower" and data["provenance"]["source"] == "recovered"
    assert data["calls"] == ["pick_and_place_cube"]
    assert quarantined(lib) == {"skills/build_tower/v1.json": b'{"name": "build_tower", "version": '}
    assert run_doctor(lib).findings == []


def test_sidecar_with_wrong_fields_is_rebuilt(lib: SkillLibrary) -> None:
    sidecar = lib.root / "skills" / "return_home" / "v1.json"
    sidecar.write_text(json.dumps({"name": "return_home", "version": "one", "description": 5}))
    assert kinds(run_doctor(lib)) == ["sidecar_damaged"]
    assert lib.read_sidecar("return_home", 1).description.startswith("Return the arm")


def test_missing_sidecar_is_rebuilt(lib: SkillLibrary) -> None:
    (lib.root / "skills" / "push_object" / "v1.json").unlink()
    report = run_doctor(lib)
    assert kinds(report) == ["sidecar_missing"]
    assert lib.read_sidecar("push_object", 1).provenance.source == "recovered"


def test_unreadable_code_is_quarantined_not_deleted(lib: SkillLibrary) -> None:
    code = lib.root / "skills" / "rotate_object" / "v1.py"
    code.write_text("def run(robot:\n    oops\n")
    sidecar_before = (lib.root / "skills" / "rotate_object" / "v1.json").read_bytes()
    report = run_doctor(lib)
    # no intact copy anywhere (a fixture seed, no run, no export): said, and not called healthy
    assert "code_unreadable" in kinds(report) and not report.healthy
    assert "could not restore it: no copy with sha256" in report.findings[0].action
    assert not code.exists()
    q = quarantined(lib)
    assert q["skills/rotate_object/v1.py"] == b"def run(robot:\n    oops\n"
    assert q["skills/rotate_object/v1.json"] == sidecar_before
    assert "rotate_object" not in lib.names()
    assert "rotate_object" not in lib.index.entries()  # the index followed the files
    assert run_doctor(lib).findings == []


def test_orphan_sidecar_and_temp_leftovers_are_quarantined(lib: SkillLibrary) -> None:
    d = lib.root / "skills" / "return_home"
    (d / "v7.json").write_text("{}")
    (d / ".tmp-abc123").write_text("half a fi")
    (lib.root / ".tmp-xyz").write_text("half a manifest")
    report = run_doctor(lib)
    assert kinds(report) == ["orphan_sidecar", "temp_file", "temp_file"]
    assert set(quarantined(lib)) == {"skills/return_home/v7.json", "skills/return_home/.tmp-abc123", ".tmp-xyz"}
    assert lib.versions("return_home") == [1]


def test_edited_code_refreshes_the_sidecar_and_needs_reverification(lib: SkillLibrary) -> None:
    lib.add((FIXTURE_SKILLS / "return_home.py").read_text().replace("0.35", "0.3"))  # v2, verified
    code = lib.root / "skills" / "return_home" / "v2.py"
    code.write_text(code.read_text().replace("Return the arm", "Bring the arm back"))
    report = run_doctor(lib)
    assert kinds(report) == ["index_stale", "sidecar_stale"]
    rec = lib.get("return_home@2")
    assert rec.description.startswith("Bring the arm back") and rec.status == "unverified"
    assert rec.provenance.extra["previous_sha256"] != rec.sha256
    assert lib.index.entries()["return_home"].description.startswith("Bring the arm back")


def test_index_out_of_sync_is_repaired(lib: SkillLibrary, embedder) -> None:
    index = lib.index
    index.delete(["build_tower"])  # missing point
    fake = IndexEntry("ghost", 3, "A skill that is not stored.", ("x",), "0" * 64)
    index.upsert([fake], embedder.embed([fake.description]))  # orphan point
    stale = IndexEntry("return_home", 9, "Wrong version.", (), "f" * 64)
    index.upsert([stale], embedder.embed([stale.description]))  # stale point
    report = run_doctor(lib)
    assert kinds(report) == ["index_orphan", "index_stale", "index_stale"] and report.healthy
    entries = lib.index.entries()
    assert "ghost" not in entries and entries["build_tower"].version == 1
    assert entries["return_home"] == SkillLibrary.entry_for(lib.get("return_home"))
    assert lib.search("pile all the blocks into one tall stack", k=3)
    assert run_doctor(lib).findings == []


def test_skill_files_added_by_hand_get_indexed(lib: SkillLibrary) -> None:
    d = lib.root / "skills" / "wave_hello"
    d.mkdir()
    (d / "v1.py").write_text("SKILL_METADATA = {'name': 'wave_hello', 'description': 'Wave the gripper to greet "
                             "someone.'}\n\ndef run(robot):\n    return True\n")
    report = run_doctor(lib)
    assert kinds(report) == ["index_stale", "sidecar_missing"]
    assert lib.search("greet a visitor by waving", k=1)[0].name == "wave_hello"


def test_damaged_index_is_moved_aside_and_rebuilt(lib: SkillLibrary, embedder) -> None:
    lib.close()
    (lib.root / "index" / "meta.json").write_text("not json")
    fresh = SkillLibrary(lib.root, embedder=embedder)
    report = run_doctor(fresh)
    assert "index_damaged" in kinds(report) and report.healthy
    assert fresh.index.count() == len(fresh.names())
    assert quarantined(fresh)["index/meta.json"] == b"not json"
    fresh.close()


def test_name_mismatch_needs_a_person(lib: SkillLibrary) -> None:
    code = lib.root / "skills" / "return_home" / "v1.py"
    code.write_text(code.read_text().replace('"name": "return_home"', '"name": "go_home"'))
    report = run_doctor(lib)
    assert "name_mismatch" in kinds(report) and not report.healthy
    assert code.exists()  # left in place


def test_damaged_manifest_is_rewritten(lib: SkillLibrary) -> None:
    (lib.root / "library.json").write_text("[]")
    report = run_doctor(lib)
    assert "manifest_damaged" in kinds(report)
    assert json.loads((lib.root / "library.json").read_text())["id"]
    assert quarantined(lib)["library.json"] == b"[]"


def test_locked_index_is_reported(lib: SkillLibrary) -> None:
    lib.close()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from pathlib import Path; from rvlab.library.index import IndexConfig, "
         "SkillIndex; idx = SkillIndex(IndexConfig(path=Path(sys.argv[1])), Path('.')); print('ready', flush=True); "
         "sys.stdin.read()", str(lib.root / "index")],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "ready"
        report = run_doctor(lib)
    finally:
        holder.communicate("", timeout=60)
    assert kinds(report) == ["index_locked"] and not report.healthy
    assert "another rvlab process" in report.findings[0].detail and str(lib.root) in report.findings[0].detail


def test_a_symlinked_code_file_is_moved_aside_never_written_through(lib: SkillLibrary, tmp_path: Path) -> None:
    outside = tmp_path / "outside.py"
    outside.write_text("print('not a stored version')\n")
    code = lib.root / "skills" / "rotate_object" / "v1.py"
    code.unlink()
    code.symlink_to(outside)
    report = run_doctor(lib)  # no exception, the whole library checked
    assert kinds(report) == ["code_missing", "index_orphan", "symlink"] and not report.healthy
    assert outside.read_text() == "print('not a stored version')\n"  # the link's target is untouched
    assert not code.exists() and not code.is_symlink()
    moved = [p for p in (lib.root / dirlayout.QUARANTINE_DIR).rglob("v1.py") if p.is_symlink()]
    assert len(moved) == 1 and moved[0].readlink() == outside
    assert "skills/rotate_object/v1.json" in quarantined(lib)  # kept, not deleted
    assert run_doctor(lib).healthy


def test_a_symlinked_skill_directory_is_not_followed(lib: SkillLibrary, tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    shutil.copytree(lib.root / "skills" / "return_home", elsewhere)
    (lib.root / "skills" / "linked_home").symlink_to(elsewhere, target_is_directory=True)
    report = run_doctor(lib)
    assert "symlink" in kinds(report) and not report.healthy
    assert sorted(p.name for p in elsewhere.iterdir()) == ["v1.json", "v1.py"]  # untouched
    assert "linked_home" not in lib.names()


def test_deleted_code_is_restored_from_the_run_that_produced_it(lib: SkillLibrary, tmp_path: Path) -> None:
    code = lib.root / "skills" / "push_object" / "v1.py"
    stored = code.read_bytes()
    sidecar = code.with_suffix(".json")
    data = json.loads(sidecar.read_text())
    data["provenance"]["run_id"] = "20260101-000000-abc"
    sidecar.write_text(json.dumps(data))
    attempt = tmp_path / "runs" / "20260101-000000-abc" / "attempts" / "push_it-1"  # the runs/ beside the library
    attempt.mkdir(parents=True)
    (attempt / "skill.py").write_bytes(stored)
    code.unlink()
    report = run_doctor(lib)
    assert kinds(report) == ["code_restored"] and report.healthy
    assert code.read_bytes() == stored and lib.get("push_object").ref == "push_object@1"


def test_deleted_code_without_a_copy_is_reported_not_called_healthy(lib: SkillLibrary) -> None:
    code = lib.root / "skills" / "push_object" / "v1.py"
    sidecar_before = code.with_suffix(".json").read_bytes()
    code.unlink()
    report = run_doctor(lib)
    assert "code_missing" in kinds(report) and not report.healthy
    assert quarantined(lib)["skills/push_object/v1.json"] == sidecar_before


def test_a_huge_code_file_is_never_read_whole(lib: SkillLibrary) -> None:
    import tracemalloc

    code = lib.root / "skills" / "rotate_object" / "v1.py"
    with open(code, "r+b") as fh:
        fh.truncate(1 << 30)  # 1 GB, sparse: only a read costs memory
    tracemalloc.start()
    try:
        assert "rotate_object" not in [r.name for r in lib.list()]
        assert any("rotate_object" in p for p in lib.problems)
        report = run_doctor(lib)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 100_000_000
    assert "code_unreadable" in kinds(report) and not report.healthy
    assert not code.exists()  # moved aside, not deleted: its size is kept in quarantine
    (moved,) = [p for p in (lib.root / dirlayout.QUARANTINE_DIR).rglob("v1.py") if "rotate_object" in str(p)]
    assert moved.stat().st_size == 1 << 30
