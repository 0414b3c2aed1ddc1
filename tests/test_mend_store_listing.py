"""A verified task's store lists the library once (`StoringSteps._store`): that listing gives both the learned
skills the code calls (`calls_learned`) and the names the naming must not clash with."""

from __future__ import annotations

from rvlab.approval import AutoApproval
from rvlab.loop import build_session
from loop_support import Collector, loop_settings


def test_a_store_lists_the_library_once(tmp_path):
    session = build_session(loop_settings(tmp_path, **{"loop.tasks": 1}), Collector(), AutoApproval())
    loop = session.loop
    steps: list[str] = []
    real_summary, real_store = loop._library_summary, loop._store

    def summary():
        steps.append("list")
        return real_summary()

    def store(*args, **kwargs):
        steps.append("store")
        real_store(*args, **kwargs)
        steps.append("stored")

    loop._library_summary, loop._store = summary, store
    try:
        result = loop.run(1)
        stored = session.library.list()
    finally:
        session.close()
    assert result["tasks"][0]["success"] and [r for r in stored if r.provenance.source == "learned"]
    assert steps[steps.index("store"):steps.index("stored") + 1] == ["store", "list", "stored"]
