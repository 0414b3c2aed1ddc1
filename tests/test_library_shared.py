"""A library shared through a Qdrant server: two library directories share one collection.

qdrant-client's local mode stands in for the server (one client in this process, handed out by
`rvlab.library.index.server_client`); everything around it is the server code path (`--qdrant-url`).
Real embeddings, real sandbox and simulator for the skills that run."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from rvlab.cli import main
from rvlab.library import index as index_module
from rvlab.library import dirlayout
from rvlab.library.shared import POINT_KIND, version_point_id
from rvlab.library.store import SkillLibrary

URL = "http://qdrant.example:6333"
COLLECTION = "team_skills"
FIXTURE_SKILLS = Path(__file__).parent / "fixtures" / "library" / "skills"

pytestmark = pytest.mark.filterwarnings("ignore:Payload indexes have no effect")


class _Connection:
    """What a library gets for the server: the one shared client; closing a connection leaves the server up."""

    def __init__(self, client) -> None:
        self._client = client

    def __getattr__(self, name: str):
        return getattr(self._client, name)

    def close(self) -> None:
        pass


@pytest.fixture
def server(tmp_path: Path, monkeypatch):
    from qdrant_client import QdrantClient

    client = QdrantClient(path=str(tmp_path / "server"))
    connected: list[str] = []

    def connect(config):
        assert config.url == URL
        connected.append(config.collection)
        return _Connection(client)

    monkeypatch.setattr(index_module, "server_client", connect)
    yield client, connected
    client.close()


def lib(root: Path, embedder, seeds: Path | None = FIXTURE_SKILLS) -> SkillLibrary:
    return SkillLibrary(root, qdrant_url=URL, qdrant_collection=COLLECTION, seed_dir=seeds, embedder=embedder)


def skill(name: str, body: str, description: str) -> str:
    return (f'SKILL_METADATA = {{"name": "{name}", "description": "{description}", "tags": ["test"]}}\n\n\n'
            "def run(robot):\n" + "".join(f"    {line}\n" for line in body.splitlines()))


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_skill_added_in_one_directory_is_listed_searched_shown_and_run_from_an_empty_one(
        tmp_path: Path, server, capsys, monkeypatch) -> None:
    monkeypatch.setenv("RVLAB_CONFIG", "/dev/null")
    monkeypatch.setenv("RVLAB_HOME", str(tmp_path / "home"))
    monkeypatch.setenv("RVLAB_LIBRARY__QDRANT_COLLECTION", COLLECTION)
    first, second = tmp_path / "machine-a" / "library", tmp_path / "machine-b" / "library"
    wide = tmp_path / "wide.py"
    wide.write_text(skill("open_wide_and_report", 'skills.call("open_gripper_skill", width=0.07)\n'
                          'w = robot.get_gripper_width()\nrobot.log("width %.3f" % w)\nreturn w > 0.05',
                          "Open the gripper wide and report its width."))
    twice = tmp_path / "twice.py"
    twice.write_text(skill("open_wide_twice", 'a = skills.call("open_wide_and_report")\n'
                           'b = skills.call("open_wide_and_report")\nreturn bool(a and b)',
                           "Open the gripper wide two times in a row."))
    for path in (wide, twice):
        code, out, err = cli(capsys, "skills", "add", str(path), "--library", str(first), "--qdrant-url", URL,
                             "--json")
        assert code == 0, err

    assert not second.exists()
    b = ("--library", str(second), "--qdrant-url", URL)
    code, out, err = cli(capsys, "skills", "list", *b, "--json")
    assert code == 0, err
    listed = {s["name"]: s for s in json.loads(out)["skills"]}
    assert {"open_wide_and_report", "open_wide_twice"} <= set(listed)
    assert listed["open_wide_twice"]["status"] == "verified"  # A's verification came along with the code

    code, out, err = cli(capsys, "skills", "search", "open the gripper wide twice", "-k", "1", *b, "--json")
    assert code == 0, err
    assert [h["name"] for h in json.loads(out)["results"]] == ["open_wide_twice"]

    code, out, err = cli(capsys, "skills", "show", "open_wide_and_report", *b, "--json")
    assert code == 0, err
    shown = json.loads(out)
    assert shown["source"] == wide.read_text()
    assert shown["provenance"]["sha256"] == hashlib.sha256(wide.read_bytes()).hexdigest()
    cached = dirlayout.code_path(second, "open_wide_and_report", 1)
    assert cached.read_bytes() == (first / "skills" / "open_wide_and_report" / "v1.py").read_bytes()

    # run from the second directory: in the sandbox, skills.call finding the other shared skill in the cache
    code, out, err = cli(capsys, "skills", "verify", "open_wide_twice", "--seed", "3", *b, "--json")
    assert code == 0, err
    assert [(r["ref"], r["ok"]) for r in json.loads(out)["results"]] == [("open_wide_twice@1", True)]
    assert set(server[1]) == {COLLECTION}  # both directories used the one named collection


def test_conflicting_versions_are_renumbered_never_overwritten(tmp_path: Path, server, embedder) -> None:
    client, _ = server
    a, b = lib(tmp_path / "a", embedder), lib(tmp_path / "b", embedder)
    a.search("warm up")  # both open the collection: the same seeds are one version each, not two
    b.search("warm up")
    seeds = len(b.names())
    assert client.count(COLLECTION).count == seeds

    ours = skill("shake_gripper", "return True", "Open and close the gripper, version of machine B.")
    theirs = skill("shake_gripper", "return 1 == 1", "Open and close the gripper, version of machine A.")
    b.add(ours, verified=None, index=False)  # stored in B while it is apart from the server: B's v1 ...
    assert a.add(theirs, verified=None).ref == "shake_gripper@1"  # ... and A shares another v1 first
    b.close()

    b = lib(tmp_path / "b", embedder)
    assert b.versions("shake_gripper") == [1, 2]  # A's v1 taken, B's own code kept as v2
    assert b.read_source("shake_gripper", 1) == theirs and b.read_source("shake_gripper", 2) == ours
    assert any("kept as shake_gripper@2" in p for p in b.problems)
    a.close()
    a = lib(tmp_path / "a", embedder)
    assert a.get("shake_gripper@2").sha256 == hashlib.sha256(ours.encode()).hexdigest()  # and A sees it
    assert client.count(COLLECTION).count == seeds + 2  # two points: nothing was overwritten

    # the same code stored again (on either side) is the same version, not a new one
    assert b.add(theirs, verified=None).ref == "shake_gripper@1"
    assert a.add(ours, verified=None).ref == "shake_gripper@2"
    assert client.count(COLLECTION).count == seeds + 2

    # a version removed in one directory leaves the shared library, and the other cache lets its copy go
    # (to its trash) instead of sharing it again
    b.remove("shake_gripper@2")
    assert versions_on(client) == seeds + 1
    a.close()
    a = lib(tmp_path / "a", embedder, seeds=None)
    assert a.versions("shake_gripper") == [1] and versions_on(client) == seeds + 1
    assert list((tmp_path / "a" / dirlayout.TRASH_DIR).rglob("shake_gripper/v2.py"))
    assert any("removed from the shared library by another library" in p for p in a.problems)
    assert a.add(ours, verified=None).ref == "shake_gripper@2"  # stored again on purpose: shared again
    b.close()
    b = lib(tmp_path / "b", embedder, seeds=None)
    assert b.versions("shake_gripper") == [1, 2] and versions_on(client) == seeds + 2
    a.close()
    b.close()


def versions_on(client) -> int:
    from qdrant_client import models

    return client.count(COLLECTION, count_filter=models.Filter(must=[models.FieldCondition(
        key="kind", match=models.MatchValue(value=POINT_KIND))])).count


def test_points_that_fail_their_checks_never_reach_the_cache(tmp_path: Path, server, embedder) -> None:
    from qdrant_client import models

    client, _ = server
    a = lib(tmp_path / "a", embedder)
    good = a.add(skill("wave_hello", "return True", "Wave hello."), verified=None)
    a.close()
    [point] = client.retrieve(COLLECTION, [version_point_id("wave_hello", 1, good.sha256)], with_payload=True,
                              with_vectors=True)
    vector, payload = point.vector, dict(point.payload)

    def plant(changes: dict, version: int = 7, name: str = "wave_hello") -> None:
        data = payload | {"version": version, "name": name,
                          "record": dict(payload["record"]) | {"version": version, "name": name}} | changes
        client.upsert(COLLECTION, points=[models.PointStruct(id=version_point_id(name, version, str(version)),
                                                             vector=vector, payload=data)])

    plant({"source": payload["source"] + "\nimport os\nos.system('echo pwned')\n"}, version=7)  # code != sha256
    plant({}, version=8, name="../../escape")  # a name that would be a path outside the cache
    plant({"record": {"not": "a sidecar"}}, version=9)
    assert payload["kind"] == POINT_KIND

    b = lib(tmp_path / "b", embedder)
    assert b.versions("wave_hello") == [1]
    assert not (tmp_path / "escape").exists() and not list(tmp_path.rglob("v8.py"))
    rejected = " | ".join(p for p in b.problems if "was not taken" in p)
    assert "wave_hello@7: the code does not match the sha256" in rejected
    assert "not a skill name" in rejected and "wave_hello@9: its record is not a valid sidecar" in rejected
    assert b.source("wave_hello") == payload["source"]
    b.close()


def test_an_unreachable_server_leaves_the_cache_usable(tmp_path: Path, embedder) -> None:
    library = SkillLibrary(tmp_path / "lib", qdrant_url="http://127.0.0.1:9", qdrant_collection=COLLECTION,
                           seed_dir=FIXTURE_SKILLS, embedder=embedder)
    assert "build_tower" in library.names()  # the cached files, with a note saying why only those
    assert any("could not be synced" in p and "Qdrant server http://127.0.0.1:9" in p for p in library.problems)
    assert library.index_config().collection == COLLECTION
