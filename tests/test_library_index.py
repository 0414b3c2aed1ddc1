"""The vector index with real Qdrant local mode and real MiniLM embeddings."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rvlab.library import dirlayout
from rvlab.library.embeddings import DIMENSION
from rvlab.library.errors import IndexUnavailable, LibraryLocked
from rvlab.library.index import IndexConfig, SkillIndex
from rvlab.library.records import Verification
from rvlab.library.store import SkillLibrary

FIXTURE_SKILLS = Path(__file__).parent / "fixtures" / "library" / "skills"
REPO = Path(__file__).resolve().parent.parent


def skill(name: str, description: str, tags=("t",), body: str = "return True") -> str:
    return (f"SKILL_METADATA = {{'name': {name!r}, 'description': {description!r}, 'tags': {list(tags)!r}}}\n\n"
            f"def run(robot):\n    {body}\n")


@pytest.fixture
def fresh(tmp_path: Path, embedder) -> SkillLibrary:
    """A new library seeded from the fixtures; its index is not built yet."""
    library = SkillLibrary(tmp_path / "lib", seed_dir=FIXTURE_SKILLS, embedder=embedder)
    yield library
    library.close()


@pytest.fixture(scope="module")
def template(tmp_path_factory, embedder) -> Path:
    root = tmp_path_factory.mktemp("index-template") / "lib"
    library = SkillLibrary(root, seed_dir=FIXTURE_SKILLS, embedder=embedder)
    library.search("warm")
    library.close()
    return root


@pytest.fixture
def lib(tmp_path: Path, template: Path, embedder) -> SkillLibrary:
    """A copy of a fixture library whose index is already built."""
    shutil.copytree(template, tmp_path / "lib")
    library = SkillLibrary(tmp_path / "lib", embedder=embedder)
    yield library
    library.close()


def test_embeddings_are_unit_384d(embedder) -> None:
    a, b, c = embedder.embed(["pick up the red cube", "grab the red block", "the weather is nice today"])
    assert len(a) == DIMENSION
    dot = lambda u, v: sum(x * y for x, y in zip(u, v))  # noqa: E731
    assert abs(dot(a, a) - 1.0) < 1e-4
    assert dot(a, b) > dot(a, c)
    assert embedder.embed_one("pick up the red cube") == pytest.approx(a, abs=1e-5)


def test_offline_flags_are_set(embedder) -> None:
    assert os.environ.get("HF_HUB_OFFLINE") == "1" and os.environ.get("TRANSFORMERS_OFFLINE") == "1"


def test_first_search_builds_the_index_from_the_files(fresh: SkillLibrary) -> None:
    lib = fresh
    assert not (lib.root / "index").exists()  # seeding writes files only
    hits = lib.search("drop a block into the container", k=3)
    assert (lib.root / "index").is_dir()
    assert lib.index.count() == len(lib.names())
    assert hits[0].name == "put_cube_in_box"
    assert [h.score for h in hits] == sorted((h.score for h in hits), reverse=True)
    assert len(hits) == 3 and all(h.version == 1 for h in hits)
    d = hits[0].to_dict()
    assert set(d) == {"name", "version", "score", "description", "tags"} and d["tags"] == ["manipulation", "box"]


def test_k_and_tags(lib: SkillLibrary) -> None:
    assert len(lib.search("move the arm", k=1)) == 1
    assert len(lib.search("move the arm", k=50)) == len(lib.names())
    assert lib.search("move the arm", k=0) == [] and lib.search("   ") == []
    hits = lib.search("move a cube", k=10, tags=["stack"])
    assert {h.name for h in hits} == {"stack_cube_on_cube", "build_tower"}
    hits = lib.search("move a cube", k=10, tags=["manipulation", "box"])  # every tag must be present
    assert {h.name for h in hits} == {"put_cube_in_box", "clear_table_into_box"}
    assert lib.search("anything", tags=["no-such-tag"]) == []
    assert len(lib.search("move a cube")) == lib.default_k == 3


def test_new_version_replaces_the_indexed_one(lib: SkillLibrary) -> None:
    lib.add(skill("push_object", "Balance a spinning top on the fingertip.", ["circus"], body="return 2"))
    hits = lib.search("balance a spinning top", k=1)
    assert (hits[0].name, hits[0].version) == ("push_object", 2)
    assert lib.index.count() == len(lib.names())  # one point per name, not per version
    # v2 regresses: retrieval goes back to the latest verified version (v1 is a seed: never verified,
    # v2's failure makes v1 the best candidate).
    lib.record_verification("push_object", 2, Verification(time=1.0, ok=False, ended="raised"))
    hits = lib.search("balance a spinning top", k=20)
    assert ("push_object", 1) in [(h.name, h.version) for h in hits]
    assert lib.index.entries()["push_object"].version == 1


def test_remove_updates_the_index(lib: SkillLibrary) -> None:
    lib.search("warm")  # build
    lib.remove("rotate_object")
    assert "rotate_object" not in lib.index.entries()
    assert all(h.name != "rotate_object" for h in lib.search("rotate a block", k=20))


def test_stale_index_hits_are_not_returned(lib: SkillLibrary) -> None:
    lib.search("warm")
    # Someone deletes a skill's files behind the library's back: the index still has the point.
    shutil.rmtree(lib.root / "skills" / "rotate_object")
    hits = lib.search("rotate or reorient a block", k=3)
    assert "rotate_object" not in [h.name for h in hits] and len(hits) == 3
    assert any("index out of sync" in p for p in lib.problems)


def test_reindex_rebuilds_everything(lib: SkillLibrary) -> None:
    lib.search("warm")
    lib.index.delete(["build_tower", "return_home"])
    seen = []
    assert lib.reindex(progress=lambda done, total: seen.append((done, total))) == len(lib.names())
    assert lib.index.count() == len(lib.names()) and seen[-1] == (len(lib.names()),) * 2
    assert lib.search("pile all the blocks into one tall stack", k=3)[0].name in {"build_tower", "stack_cube_on_cube"}


def test_index_reopens_after_close_and_survives_restart(lib: SkillLibrary, embedder) -> None:
    lib.search("warm")
    lib.close()
    again = SkillLibrary(lib.root, embedder=embedder)
    assert not again.index.created and again.index.count() == len(again.names())
    assert again.search("send the gripper to a point", k=3)
    again.close()


def test_copied_library_works_with_or_without_its_index(lib: SkillLibrary, tmp_path: Path, embedder) -> None:
    lib.search("warm")
    lib.close()
    with_index = tmp_path / "copy1"
    shutil.copytree(lib.root, with_index)
    without = tmp_path / "copy2"
    shutil.copytree(lib.root, without, ignore=shutil.ignore_patterns("index"))
    for root in (with_index, without):
        other = SkillLibrary(root, embedder=embedder)
        assert other.search("drop a block into the container", k=1)[0].name == "put_cube_in_box"
        other.close()


def test_handles_in_one_process_share_the_index(lib: SkillLibrary, embedder) -> None:
    lib.search("warm")
    other = SkillLibrary(lib.root, embedder=embedder)  # e.g. the lab and its loop
    assert other.search("drop a block into the container", k=1)[0].name == "put_cube_in_box"
    assert other.index is lib.index
    other.close()
    assert lib.search("drop a block into the container", k=1)  # still open for the first handle


def test_index_lock_is_per_file_handle(lib: SkillLibrary, tmp_path: Path) -> None:
    lib.search("warm")
    with pytest.raises(LibraryLocked) as info:
        SkillIndex(IndexConfig(path=lib.root / "index"), lib.root)  # bypassing the shared handle
    msg = str(info.value)
    assert str(lib.root) in msg and "another rvlab process" in msg and "--qdrant-url" in msg


def test_second_process_gets_a_clear_message(lib: SkillLibrary) -> None:
    lib.search("warm")
    env = dict(os.environ, RVLAB_CONFIG=os.devnull)  # no config file
    proc = subprocess.run([sys.executable, "-m", "rvlab", "skills", "search", "pick up a cube", "--library",
                           str(lib.root)], capture_output=True, text=True, env=env, cwd=REPO, timeout=120)
    assert proc.returncode == 2  # as a run refused for the same reason (LibraryLocked.exit_status)
    assert "Traceback" not in proc.stderr
    assert str(lib.root) in proc.stderr and "in use by another rvlab process" in proc.stderr
    # ... while reading commands keep working
    proc = subprocess.run([sys.executable, "-m", "rvlab", "skills", "list", "--library", str(lib.root)],
                          capture_output=True, text=True, env=env, cwd=REPO, timeout=120)
    assert proc.returncode == 0 and "build_tower" in proc.stdout


def test_damaged_local_index_gives_clear_error_and_reindex_repairs(lib: SkillLibrary, embedder) -> None:
    lib.search("warm")
    lib.close()
    (lib.root / "index" / "meta.json").write_text("{ broken")
    other = SkillLibrary(lib.root, embedder=embedder)
    with pytest.raises(IndexUnavailable) as info:
        other.search("anything")
    assert "rvlab skills reindex" in str(info.value) and "skill files are intact" in str(info.value)
    assert other.reindex() == len(other.names())
    assert other.search("drop a block into the container", k=1)[0].name == "put_cube_in_box"
    quarantined = list((lib.root / dirlayout.QUARANTINE_DIR).rglob("meta.json"))
    assert quarantined and quarantined[0].read_text() == "{ broken"  # moved aside, not deleted
    other.close()


def test_unreachable_server_gives_clear_error(tmp_path: Path, embedder) -> None:
    lib = SkillLibrary(tmp_path / "lib", seed_dir=FIXTURE_SKILLS, embedder=embedder,
                       qdrant_url="http://127.0.0.1:9")
    with pytest.raises(IndexUnavailable, match=r"Qdrant server http://127.0.0.1:9"):
        lib.search("anything")
    assert lib.index_config().collection.startswith("rvlab_skills_") and lib.library_id[:12] in \
        lib.index_config().collection


def test_vector_size_mismatch_recreates_the_collection(tmp_path: Path) -> None:
    from qdrant_client import QdrantClient, models

    path = tmp_path / "idx"
    client = QdrantClient(path=str(path))
    client.create_collection("rvlab_skills", vectors_config=models.VectorParams(size=8, distance=models.Distance.DOT))
    client.close()
    idx = SkillIndex(IndexConfig(path=path), tmp_path)
    assert idx.created and idx.count() == 0
    idx.close()


def test_writes_fail_cleanly_while_another_process_holds_the_index(lib: SkillLibrary, embedder) -> None:
    lib.close()
    holder = SkillIndex(IndexConfig(path=lib.root / "index"), lib.root)  # stands in for another process
    try:
        other = SkillLibrary(lib.root, embedder=embedder)
        with pytest.raises(LibraryLocked):
            other.add(skill("brand_new", "Something new."))
        with pytest.raises(LibraryLocked):
            other.remove("build_tower")
        assert "brand_new" not in other.names() and "build_tower" in other.names()  # nothing half-done
    finally:
        holder.close()
    assert other.add(skill("brand_new", "Something new.")).ref == "brand_new@1"
    other.close()


def test_exit_closes_the_index_before_the_interpreter_tears_down(lib: SkillLibrary) -> None:
    """A process that exits holding a library closes its index in the exit handlers, not in a finalizer.

    The child runs the interpreter's exit handlers itself, then waits: its index must be free already
    (left to the client's finalizer, the close could import while a daemon thread held an import lock,
    and the process hung at exit)."""
    lib.close()
    child = subprocess.Popen(
        [sys.executable, "-c", "import atexit, sys; from rvlab.library.store import SkillLibrary; "
         f"SkillLibrary({str(lib.root)!r}).hold(warm=False); atexit._run_exitfuncs(); "
         "print('exited', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        assert child.stdout.readline().strip() == "exited"
        SkillIndex(IndexConfig(path=lib.root / "index"), lib.root).close()  # LibraryLocked if still held
    finally:
        child.communicate("", timeout=60)
    assert child.returncode == 0


def test_preload_in_the_background(fresh: SkillLibrary) -> None:
    thread = fresh.preload()
    thread.join(timeout=120)
    assert not thread.is_alive() and fresh.preload_error is None
    assert fresh.embedder.loaded and fresh.index.count() == len(fresh.names())
