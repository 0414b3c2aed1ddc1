"""Retrieval quality: paraphrased queries over the fixture library (top-3 must be 100%)."""

from __future__ import annotations

import json
from pathlib import Path

from rvlab.library.store import SkillLibrary

FIXTURES = Path(__file__).parent / "fixtures" / "library"


def test_paraphrased_queries_find_the_right_skill(tmp_path: Path, embedder, capsys, record_property) -> None:
    queries = json.loads((FIXTURES / "queries.json").read_text())["queries"]
    lib = SkillLibrary(tmp_path / "lib", seed_dir=FIXTURES / "skills", embedder=embedder)
    names = lib.names()
    assert len(names) >= 12 and len(queries) >= 20
    assert len({r.description for r in lib.list()}) == len(names)  # distinct descriptions
    assert {q["expected"] for q in queries} <= set(names)
    top1 = top3 = 0
    misses = []
    for item in queries:
        hits = [h.name for h in lib.search(item["query"], k=3)]
        top1 += hits[0] == item["expected"]
        top3 += item["expected"] in hits
        if hits[0] != item["expected"]:
            misses.append(f"{item['query']!r}: expected {item['expected']}, got {hits}")
    lib.close()
    n = len(queries)
    record_property("retrieval_top1", top1 / n)
    record_property("retrieval_top3", top3 / n)
    with capsys.disabled():
        print(f"\nretrieval over {len(names)} skills, {n} queries: top-1 {top1}/{n} ({top1 / n:.0%}), "
              f"top-3 {top3}/{n} ({top3 / n:.0%})")
        for m in misses:
            print("  not first:", m)
    assert top3 == n, misses
