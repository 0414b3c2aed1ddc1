"""`rvlab bench library [--json]`: how fast the skill library embeds, searches and rebuilds its index.

Figures, not assertions (the machine is shared; a timed test would be flaky): model load, embedding time
per description (one at a time, as `add` does, and batched, as `reindex` does), query latency at 10, 100
and 1,000 synthetic skills in embedded local mode with the model already loaded (target <= 20 ms per
query at 1,000), and reindex time at each size. Everything happens in a temporary library.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

SIZES = (10, 100, 1000)
QUERY_TARGET_MS = 20.0

_VERBS = ["pick up", "push", "stack", "rotate", "slide", "lift", "place", "sort", "align", "drop", "carry", "tap"]
_THINGS = ["the red cube", "a green block", "the blue cylinder", "every cube", "the yellow block", "two cubes",
           "the smallest object", "the box lid", "the nearest item", "a tall stack"]
_WHERE = ["into the box", "onto the left corner", "next to the robot base", "in a straight line",
          "on top of the tower", "towards the camera", "away from the edge", "into the centre of the table",
          "behind the box", "along the front edge"]
_HOW = ["slowly and carefully", "with the gripper rotated", "without touching other objects", "in one motion",
        "after checking it is free", "and then return home", "while logging positions", "using a side grasp"]


def synthetic_description(i: int) -> str:
    """Distinct, plausible descriptions (12 x 10 x 10 x 8 combinations) so search has real work to do."""
    verb = _VERBS[i % len(_VERBS)]
    thing = _THINGS[(i // len(_VERBS)) % len(_THINGS)]
    where = _WHERE[(i // (len(_VERBS) * len(_THINGS))) % len(_WHERE)]
    how = _HOW[(i * 7 + 3) % len(_HOW)]
    return f"{verb.capitalize()} {thing} {where} {how} (variant {i})."


def synthetic_source(i: int) -> str:
    return (
        "SKILL_METADATA = {\n"
        f"    \"name\": \"synthetic_{i:04d}\",\n"
        f"    \"description\": {json.dumps(synthetic_description(i))},\n"
        f"    \"tags\": [\"synthetic\", \"group{i % 10}\"],\n"
        "}\n\n\n"
        "def run(robot, target_xyz=(0.5, 0.0, 0.2)):\n"
        "    return robot.move_ee(list(target_xyz))\n"
    )


_QUERIES = ["put the red block in the box", "stack the cubes into a tower", "rotate the blue cylinder",
            "move an object to the corner", "slide the block away from the edge", "lift the nearest thing",
            "line up the cubes", "carry two blocks behind the box", "tap the lid gently",
            "drop every cube into the centre"]


def _queries(n: int, salt: str) -> list[str]:
    """Distinct query strings (the embedder caches repeats; a benchmark must not measure the cache)."""
    return [f"{_QUERIES[i % len(_QUERIES)]} please ({salt} {i})" for i in range(n)]


def _stats_ms(samples: list[float]) -> dict[str, float]:
    ms = sorted(s * 1000 for s in samples)
    p95 = ms[min(len(ms) - 1, int(round(0.95 * (len(ms) - 1))))]
    return {"p50": round(statistics.median(ms), 2), "p95": round(p95, 2), "mean": round(statistics.fmean(ms), 2),
            "max": round(ms[-1], 2)}


def run_bench(queries: int = 50, sizes: tuple[int, ...] = SIZES, progress=None) -> dict[str, Any]:
    from rvlab.library.embeddings import MODEL_NAME, _torch_threads, get_embedder
    from rvlab.library.store import SkillLibrary

    say = progress or (lambda msg: None)
    say("loading the embedding model")
    embedder = get_embedder()
    t = time.perf_counter()
    was_loaded = embedder.loaded
    embedder.load()
    load_s = time.perf_counter() - t
    embedder.embed(["warm up"])  # first forward pass allocates; not part of the figures

    descriptions = [synthetic_description(i) for i in range(200)]
    say("embedding 200 descriptions one at a time and batched")
    singles = []
    for d in descriptions[:100]:
        t = time.perf_counter()
        embedder.embed([d])
        singles.append(time.perf_counter() - t)
    t = time.perf_counter()
    embedder.embed(descriptions)
    batched_ms = (time.perf_counter() - t) / len(descriptions) * 1000

    result: dict[str, Any] = {
        "model": MODEL_NAME,
        "mode": "local",
        "torch_threads": _torch_threads(),
        "model_load_s": round(load_s, 3) if not was_loaded else None,
        "embed_ms_per_description": {"single": _stats_ms(singles), "batched": round(batched_ms, 3)},
        "query_ms": {},
        "query_ms_tag_filter": {},
        "index_search_ms": {},  # the Qdrant part alone (query vector precomputed)
        "reindex_s": {},
        "populate_s": {},
        "query_target_ms_at_1000": QUERY_TARGET_MS,
    }
    with tempfile.TemporaryDirectory(prefix="rvlab-bench-library-") as tmp:
        for size in sizes:
            root = Path(tmp) / f"lib{size}"
            say(f"{size} skills: writing files")
            lib = SkillLibrary(root, seed_dir=None, embedder=embedder)
            t = time.perf_counter()
            for i in range(size):
                lib.add(synthetic_source(i), {"source": "learned", "task": "bench"}, verified=None, index=False)
            result["populate_s"][str(size)] = round(time.perf_counter() - t, 3)
            lib.index  # first open builds the index; the timed figure is the explicit reindex below
            say(f"{size} skills: reindex")
            t = time.perf_counter()
            lib.reindex()
            result["reindex_s"][str(size)] = round(time.perf_counter() - t, 3)
            say(f"{size} skills: {queries} queries")
            qs = _queries(queries, f"size {size}")
            lib.search("warm up the search path", 3)
            samples, filtered = [], []
            for q in qs:
                t = time.perf_counter()
                hits = lib.search(q, 3)
                samples.append(time.perf_counter() - t)
                assert hits, "search returned nothing"
            for q in qs:
                t = time.perf_counter()
                lib.search(q + " tagged", 3, tags=["group3"])
                filtered.append(time.perf_counter() - t)
            vectors = embedder.embed(qs[:20])
            index_only = []
            for v in vectors:
                t = time.perf_counter()
                lib.index.search(v, 3)
                index_only.append(time.perf_counter() - t)
            result["query_ms"][str(size)] = _stats_ms(samples)
            result["index_search_ms"][str(size)] = _stats_ms(index_only)
            result["query_ms_tag_filter"][str(size)] = _stats_ms(filtered)
            lib.close()
    at_1000 = result["query_ms"].get("1000")
    result["meets_query_target"] = None if at_1000 is None else at_1000["p50"] <= QUERY_TARGET_MS
    return result


def bench_steps(sizes: tuple[int, ...] = SIZES) -> int:
    """The phases `run_bench` reports: loading the model, embedding, then three for each library size."""
    return 2 + 3 * len(sizes)


def cmd_bench_library(args: argparse.Namespace, settings: Any) -> int:
    from rvlab.progress import StatusLine

    as_json = getattr(args, "json", False)
    # a status line on stderr: phase k of n and the time so far (the phases differ too much to estimate)
    status = StatusLine(sys.stderr, "bench library", total=bench_steps(), unit="phase", estimate=False)
    try:
        result = run_bench(progress=status.step)
    finally:
        status.close()
    if as_json:
        print(json.dumps(result, indent=2))
        return 0
    e = result["embed_ms_per_description"]
    print(f"model {result['model']} ({result['torch_threads']} torch threads)"
          + (f", loaded in {result['model_load_s']:.2f} s" if result["model_load_s"] is not None else ""))
    print(f"embedding per description: {e['single']['p50']:.2f} ms alone (p50), {e['batched']:.2f} ms batched")
    for size in result["query_ms"]:
        q, f = result["query_ms"][size], result["query_ms_tag_filter"][size]
        print(f"{int(size):>5} skills: query p50 {q['p50']:.2f} ms, p95 {q['p95']:.2f} ms "
              f"(index alone p50 {result['index_search_ms'][size]['p50']:.2f} ms, tag filter p50 {f['p50']:.2f} ms)"
              f"; reindex {result['reindex_s'][size]:.2f} s")
    verdict = result["meets_query_target"]
    print(f"target <= {QUERY_TARGET_MS:.0f} ms per query at 1,000 skills: " + ("met" if verdict else "NOT met"))
    return 0
