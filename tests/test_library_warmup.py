"""The embedding model off a run's critical path: `hold()` takes the library and starts the model loading in
the background; reading by name never waits for it; a search or a store waits for that one load (nothing is
stored without its vector); a model that cannot load fails at the search with the load's own error.

Real Qdrant local mode and the real MiniLM model: the embedder here is the real one whose `load` is held
shut by a gate until the test opens it, so "not yet loaded" is a state the test controls, not a race.
"""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import pytest

from rvlab.library.embeddings import Embedder
from rvlab.library.store import SkillLibrary

FIXTURE_SKILLS = Path(__file__).parent / "fixtures" / "library" / "skills"
LOAD_ERROR = "cannot load the embedding model: No module named 'torch'; install rvlab's dependencies"


class GatedEmbedder(Embedder):
    """The real model, handed over only when `gate` opens (or the load fails with `fail`); counts loads."""

    def __init__(self, real: Embedder, gate: threading.Event, fail: str = "") -> None:
        super().__init__()
        self.real, self.gate, self.fail = real, gate, fail
        self.loads = 0

    def load(self) -> "GatedEmbedder":
        with self._load_lock:
            if self._model is None:
                self.loads += 1
                assert self.gate.wait(120), "the test never opened the gate"
                if self.fail:
                    raise RuntimeError(self.fail)
                self._model = self.real._model
        return self


@pytest.fixture(scope="module")
def template(tmp_path_factory, embedder) -> Path:
    """A library whose index is built (as a user's is after its first run)."""
    root = tmp_path_factory.mktemp("warmup-template") / "lib"
    library = SkillLibrary(root, seed_dir=FIXTURE_SKILLS, embedder=embedder)
    library.search("warm")
    library.close()
    return root


def gated_library(tmp_path: Path, template: Path, embedder: Embedder, fail: str = "") -> tuple[SkillLibrary,
                                                                                                  GatedEmbedder,
                                                                                                  threading.Event]:
    shutil.copytree(template, tmp_path / "lib")
    gate = threading.Event()
    model = GatedEmbedder(embedder, gate, fail)
    return SkillLibrary(tmp_path / "lib", embedder=model), model, gate


def in_thread(fn) -> tuple[threading.Thread, list]:
    out: list = []

    def run() -> None:
        try:
            out.append(fn())
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            out.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, out


def test_hold_returns_with_the_model_still_loading_and_a_search_waits_for_that_load(tmp_path, template, embedder):
    library, model, gate = gated_library(tmp_path, template, embedder)
    try:
        assert library.hold() is library and library.index.count() == len(library.names())  # held, index open
        assert not library.vectors_ready  # the model is not loaded: hold did not wait for it
        assert library.get("put_cube_in_box").name == "put_cube_in_box"  # by name: no vectors needed
        searching, found = in_thread(lambda: library.search("drop a block into the container", k=1))
        searching.join(0.5)
        assert searching.is_alive() and found == []  # blocked on the load under way
        gate.set()
        searching.join(120)
        assert [h.name for h in found[0]] == ["put_cube_in_box"]  # the same hit a loaded model gives
        assert model.loads == 1 and library.vectors_ready  # one load, not a second one for the search
    finally:
        gate.set()
        library.close()


def test_a_store_while_the_model_loads_waits_and_is_found_afterwards(tmp_path, template, embedder):
    library, model, gate = gated_library(tmp_path, template, embedder)
    source = ("SKILL_METADATA = {'name': 'wave_the_gripper', 'description': 'Wave the open gripper from side to "
              "side above the table.', 'tags': ['gesture']}\n\ndef run(robot):\n    return True\n")
    try:
        library.hold()
        storing, stored = in_thread(lambda: library.add(source))
        storing.join(0.5)
        assert storing.is_alive() and stored == []  # the store needs the description's vector: it waits
        gate.set()
        storing.join(120)
        assert stored[0].ref == "wave_the_gripper@1"
        assert "wave_the_gripper" in library.index.entries()  # indexed, not only written
        assert library.search("wave the gripper side to side", k=1)[0].name == "wave_the_gripper"
    finally:
        gate.set()
        library.close()


def test_a_model_that_cannot_load_fails_the_search_with_its_own_error_not_the_hold(tmp_path, template, embedder):
    library, model, gate = gated_library(tmp_path, template, embedder, fail=LOAD_ERROR)
    gate.set()
    try:
        library.hold()  # the run starts: the library is held and readable
        assert library.get("return_home").name == "return_home"
        background = model.preload()  # the load hold started (one per embedder): let it fail first
        background.join(120)
        assert str(model.load_error) == LOAD_ERROR
        with pytest.raises(RuntimeError) as raised:
            library.search("bring the arm back", k=1)
        assert str(raised.value) == LOAD_ERROR  # the load's one line, where the vectors were needed
        assert model.loads == 2  # the search tried the load again rather than trust a stale failure
    finally:
        library.close()
