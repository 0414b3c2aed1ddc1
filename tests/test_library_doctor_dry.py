"""`skills doctor --dry-run` changes nothing and says what it would do; each path is printed once; a seed
skill whose files had to be quarantined is re-seeded (issue 16)."""

from __future__ import annotations

import json
from pathlib import Path


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and "index" not in p.relative_to(root).parts}


def test_dry_run_then_repair_re_seeds_a_quarantined_seed(tmp_path: Path, rvlab) -> None:
    home = tmp_path / "home"
    assert rvlab(home, "skills", "list")[0] == 0  # creates and seeds the library
    library = home / "library"
    code = library / "skills" / "open_gripper_skill" / "v1.py"
    code.write_text("def run(robot:\n")  # the code and its sidecar both damaged: no way to tell what was stored
    code.with_suffix(".json").write_text("{not json")
    before = snapshot(library)

    status, out, err = rvlab(home, "skills", "doctor", "--dry-run", "--json")
    report = json.loads(out)
    assert report["dry_run"] and status == 0, err  # re-seeding would repair everything
    kinds = [f["kind"] for f in report["findings"]]
    assert "code_unreadable" in kinds and "seed_reseeded" in kinds
    assert all(str(tmp_path) in f["path"] and "rvlab-doctor-" not in f["path"] + f["action"]
               for f in report["findings"])  # the real library's paths, not the copy's
    assert snapshot(library) == before and not (library / "quarantine").exists()  # nothing changed

    status, out, _ = rvlab(home, "skills", "doctor", "--dry-run")
    lines = [line for line in out.splitlines() if line.startswith("[")]
    assert lines and all(line.startswith("[would repair]") for line in lines)
    for line in lines:
        path = line.split(": ", 2)[1]
        assert line.count(path) == 1, line  # each path once
    assert "dry run: nothing was changed" in out.splitlines()[-1]

    status, out, err = rvlab(home, "skills", "doctor", "--json")
    report = json.loads(out)
    assert status == 0 and report["healthy"] and not report["dry_run"], err
    (reseeded,) = [f for f in report["findings"] if f["kind"] == "seed_reseeded"]
    assert "re-seeded it from" in reseeded["action"]
    assert list((library / "quarantine").rglob("open_gripper_skill/v1.py"))  # the damaged file is kept
    shown = json.loads(rvlab(home, "skills", "show", "open_gripper_skill", "--json")[1])
    assert shown["provenance"]["source"] == "seed" and "def run(robot, width" in shown["source"]
    assert json.loads(rvlab(home, "skills", "doctor", "--json")[1])["findings"] == []  # healthy now
