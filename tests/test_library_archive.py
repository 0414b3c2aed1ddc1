"""Export and import: one archive moves a library; imports merge and can never write outside it."""

from __future__ import annotations

import io
import tarfile
from pathlib import Path

import pytest

from rvlab.library.archive import export_library, import_library
from rvlab.library.errors import LibraryError
from rvlab.library.store import SkillLibrary

FIXTURE_SKILLS = Path(__file__).parent / "fixtures" / "library" / "skills"


def make(tmp_path: Path, name: str, embedder, seeds=FIXTURE_SKILLS) -> SkillLibrary:
    return SkillLibrary(tmp_path / name, seed_dir=seeds, embedder=embedder)


def test_roundtrip(tmp_path: Path, embedder) -> None:
    a = make(tmp_path, "a", embedder)
    a.add((FIXTURE_SKILLS / "return_home.py").read_text().replace("0.35", "0.3"), {"source": "learned",
                                                                                   "task": "go home lower"})
    a.record_use("return_home", ok=True)
    archive = tmp_path / "lib.tar.gz"
    assert export_library(a, archive) == (len(a.names()), len(a.names()) + 1)
    with tarfile.open(archive) as tar:
        names = tar.getnames()
    assert "rvlab-library/library.json" in names and "rvlab-library/skills/return_home/v2.py" in names
    assert not any("/index" in n for n in names)

    b = make(tmp_path, "b", embedder, seeds=None)
    report = import_library(b, archive)
    assert len(report.added) == len(a.names()) + 1 and not report.refused
    assert b.names() == a.names()
    assert b.source("return_home@2") == a.source("return_home@2")
    rec = b.get("return_home@2")
    assert rec.provenance.source == "imported" and rec.provenance.extra["original_source"] == "learned"
    assert rec.provenance.task == "go home lower" and (rec.uses, rec.successes) == (1, 1)
    assert rec.status == "verified" and b.get("return_home").version == 2
    assert b.search("go back to the starting pose", k=1)[0].name == "return_home"

    again = import_library(b, archive)  # importing twice adds nothing
    assert again.added == [] and len(again.skipped) == len(report.added)
    a.close()
    b.close()


def test_import_merges_conflicting_names_as_new_versions(tmp_path: Path, embedder) -> None:
    a = make(tmp_path, "a", embedder)
    archive = tmp_path / "a.tar.gz"
    export_library(a, archive)
    b = make(tmp_path, "b", embedder, seeds=None)
    b.add((FIXTURE_SKILLS / "return_home.py").read_text().replace("Return the arm", "Send the arm"))
    report = import_library(b, archive)
    assert "return_home@2" in report.added and b.versions("return_home") == [1, 2]
    assert "Send the arm" in b.source("return_home@1")  # the local version is untouched
    a.close()
    b.close()


def test_policy_check_refuses_code(tmp_path: Path, embedder) -> None:
    a = make(tmp_path, "a", embedder)
    archive = tmp_path / "a.tar.gz"
    export_library(a, archive)
    b = make(tmp_path, "b", embedder, seeds=None)
    report = import_library(b, archive, policy_check=lambda src: ["import math not allowed"] if "import math" in src
                            else [])
    refused = {r["member"].split(":")[-1] for r in report.refused}
    assert refused == {"find_nearest_object/v1.py", "rotate_object/v1.py"}
    assert "find_nearest_object" not in b.names() and "build_tower" in b.names()
    a.close()
    b.close()


def _add_bytes(tar: tarfile.TarFile, name: str, data: bytes, **kw) -> None:
    info = tarfile.TarInfo(name)
    info.size = len(data)
    for k, v in kw.items():
        setattr(info, k, v)
    tar.addfile(info, io.BytesIO(data))


GOOD = b"SKILL_METADATA = {'name': 'ok_skill', 'description': 'Fine.'}\n\ndef run(robot):\n    return True\n"


def test_hostile_archive_cannot_write_outside(tmp_path: Path, embedder) -> None:
    archive = tmp_path / "evil.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        _add_bytes(tar, "../escape.py", GOOD)
        _add_bytes(tar, "/tmp/abs/skills/ok_skill/v1.py", GOOD)
        _add_bytes(tar, "rvlab-library/skills/../../evil/v1.py", GOOD)
        _add_bytes(tar, "skills/bad name/v1.py", GOOD)
        _add_bytes(tar, "skills/link_skill/v1.py", b"", type=tarfile.SYMTYPE, linkname="/etc/passwd")
        _add_bytes(tar, "skills/big_skill/v1.py", b"#" * 2_000_000)
        _add_bytes(tar, "skills/wrong_name/v1.py", GOOD)
        _add_bytes(tar, "skills/ok_skill/v1.py", GOOD)
        _add_bytes(tar, "skills/ok_skill/v1.json", b"{ damaged")
        _add_bytes(tar, "skills/only_sidecar/v1.json", b"{}")
    lib = make(tmp_path, "lib", embedder, seeds=None)
    before = sorted(p.name for p in tmp_path.iterdir())
    report = import_library(lib, archive)
    assert report.added == ["ok_skill@1"]
    refused = " | ".join(f"{r['member']}: {r['reason']}" for r in report.refused)
    assert "not a regular file" in refused and "larger than" in refused and "names 'ok_skill'" in refused
    assert "sidecar without code" in refused
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert lib.names() == ["ok_skill"]
    rec = lib.get("ok_skill")
    assert rec.provenance.source == "imported" and rec.provenance.extra["note"] == "archive sidecar was damaged"
    lib.close()


def test_damaged_archive(tmp_path: Path, embedder) -> None:
    bad = tmp_path / "bad.tar.gz"
    bad.write_bytes(b"\x1f\x8b\x08 this is not gzip at all")
    lib = make(tmp_path, "lib", embedder, seeds=None)
    with pytest.raises(LibraryError, match="bad.tar.gz"):
        import_library(lib, bad)
    assert lib.names() == []
