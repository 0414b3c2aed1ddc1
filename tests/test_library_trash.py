"""`skills rm` of a skill others call warns and refuses without --force; removed skills go to a trash that
`skills trash` lists and `skills restore` puts back (issue 16)."""

from __future__ import annotations

import json
from pathlib import Path

CALLER = '''SKILL_METADATA = {
    "name": "open_twice",
    "description": "Open the gripper twice using the seed skill.",
    "tags": ["gripper"],
}


def run(robot):
    skills.call("open_gripper_skill")
    return skills.call("open_gripper_skill")
'''


def test_rm_of_a_called_skill_refuses_then_force_and_restore(tmp_path: Path, rvlab) -> None:
    home = tmp_path / "home"
    caller = tmp_path / "open_twice.py"
    caller.write_text(CALLER)
    code, _, err = rvlab(home, "skills", "add", str(caller), "--no-verify")
    assert code == 0, err
    code, _, err = rvlab(home, "skills", "rm", "open_gripper_skill")
    assert code == 1
    (line,) = err.strip().splitlines()
    assert "open_gripper_skill is called by open_twice@1" in line and "--force" in line
    assert (home / "library" / "skills" / "open_gripper_skill" / "v1.py").is_file()  # untouched
    code, out, err = rvlab(home, "skills", "rm", "open_gripper_skill", "--force")
    assert code == 0, err
    assert "open_twice@1 call open_gripper_skill" in err and "skills restore" in out
    trash = json.loads(rvlab(home, "skills", "trash", "--json")[1])["trash"]
    assert [(e["name"], e["versions"]) for e in trash] == [("open_gripper_skill", [1])]
    code, out, err = rvlab(home, "skills", "restore", "open_gripper_skill")
    assert code == 0, err
    assert "restored open_gripper_skill@1" in out
    listing = json.loads(rvlab(home, "skills", "list", "--json")[1])
    assert "open_gripper_skill" in {s["name"] for s in listing["skills"]}
    found = json.loads(rvlab(home, "skills", "search", "open the gripper fingers", "--json")[1])
    assert "open_gripper_skill" in [h["name"] for h in found["results"]]  # indexed again
    code, _, err = rvlab(home, "skills", "restore", "open_gripper_skill")  # the trash is empty now
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert "the trash is empty" in err
