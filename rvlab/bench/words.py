"""`rvlab bench words`: how often rvlab's translation of words into checks means what the person meant, on
generated phrasings (rvlab.goals.phrasing) of generated goals (rvlab.goals.generate).

Each draw is a goal with a witness, said `--phrasings` ways; each phrasing is derived into checks exactly as
`rvlab solve TEXT --dry-run` derives them (rvlab.tasks.given.prepare: the phrase rules first, then the `words`
role of the configured LLM backend, re-asked with the problems), then judged without physics
(rvlab.bench.words_judge): the solver's predicted end state for the derived checks, judged by the intended
ones. Outcomes: meant, wrong (valid, solvable, and not what was meant: the worst case), refused (no valid or
solvable checks: a run would be critic-only); origins: rules, model, none.

What the figure is and is not: the phrasings are made from rvlab's own words (the predicates' templates), so a
high share meant here is necessary, not sufficient; the held-out words suite (scenes/suites/) stays the figure
that counts. What it is for: a wrong derivation seen on that suite may be fixed only once a generated test
shows the same gap, and this bench finds such gaps in general, recordable (`--record`) and replayable.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from typing import Any, Callable, Sequence

from rvlab.agents.llm.base import LLMError
from rvlab.bench.words_judge import Derivation, Deriver, judge, skill_part, tally
from rvlab.config import Settings
from rvlab.goals.check import to_dicts
from rvlab.goals.generate import FIXTURE_SCENES, SCENES, DrawnGoal, draw_fixture_goal, draw_goal
from rvlab.goals.generate_start_places import draw_start_place_goal
from rvlab.goals.phrasing import Phrasing, phrasings
from rvlab.goals.readback import readback
from rvlab.textsafe import terminal_text

__all__ = ["ALL_SCENES", "derive_with", "draw_judged_goal", "run_words_bench", "cmd_bench_words"]

ALL_SCENES = SCENES + FIXTURE_SCENES
ORIGIN_OF = {"phrase_rules": "rules", "llm": "model"}
"""rvlab.tasks.given's checks_origin -> the bench's origin (anything else: none)."""
REDRAWS = 200
"""Draws tried for one goal that fits (nearly every witness goal does; with --max-checks 2, about one in four)."""
SKIPPED = ("more_checks", "refused_as_given", "no_prediction", "too_long")
"""Why a draw is passed over: more checks than asked, refused by rvlab as given checks, no prediction, or fewer
different phrasings of it short enough to type (rvlab.goals.phrasing.MAX_CHARS) than asked."""
FAILED_IN_A_ROW = 3
"""Transient LLM failures (after the backend's own retries) in a row that end the bench: one costs a phrasing
(counted refused, with the error), a server that went away costs the rest."""
Progress = Callable[[int, int, str, int], None]
START_PLACE_SHARE = 0.25
"""Of the draws on scenes without fixtures: a goal whose places are start places (a swap, a place another object
leaves, a move closer to or further from one: rvlab.goals.generate_start_places), which `draw_goal` never draws.
Decided per draw by a generator of its own, and drawn from one of its own, so the main generator is not spent on
them."""


def derive_with(llm: Any, settings: Settings, rules: bool = True) -> Deriver:
    """The derivation `rvlab solve TEXT --dry-run` makes (tasks.given.prepare), through `llm`; with `rules=False`
    the phrase rules are skipped, so the model derives every phrasing."""
    from rvlab.tasks.given import prepare
    from rvlab.tasks.taskfile import TaskSpec

    def derive(p: Phrasing, obs: Any) -> Derivation:
        spec = TaskSpec(name="words_bench", description=p.text, scene=p.scene, seed=p.seed)
        given = prepare(spec, obs, llm=llm, settings=settings, rules=rules)
        checks = to_dicts(given.proposal.checks) \
            if given.proposal is not None else []
        return Derivation(checks, ORIGIN_OF.get(given.checks_origin, "none") if checks else "none",
                          list(given.problems), len(given.calls),
                          sum(c.response.prompt_tokens + c.response.completion_tokens for c in given.calls),
                          round(sum(c.response.latency_s for c in given.calls), 3), list(given.selected))

    return derive


def accepted(goal: DrawnGoal) -> bool:
    """Would rvlab run the drawn checks given as checks (tasks.given.prepare: validation, geometry, the solver's
    proof)? A goal it refuses as given can be meant by no derivation: that is validation's matter, not words'."""
    from rvlab.tasks.given import prepare
    from rvlab.tasks.taskfile import TaskSpec

    spec = TaskSpec(name="words_bench", description="", checks=goal.checks, scene=goal.scene, seed=goal.seed)
    return not prepare(spec, goal.observation).problems


def draw_judged_goal(rng: random.Random, scenes: Sequence[str], max_checks: int = 0, start_places: bool = False
                     ) -> tuple[DrawnGoal, set[int], dict[str, int]]:
    """A goal on one of `scenes` (fixture scenes draw fixture goals; with `start_places`, a start-place goal on
    one of the others), of at most `max_checks` checks (0: any), that rvlab accepts as given checks and whose
    checks the solver predicts; also the checks a skill achieves, and the draws passed over, by reason."""
    passed = dict.fromkeys(SKIPPED, 0)
    plain = tuple(s for s in scenes if s in SCENES)
    for _ in range(REDRAWS):
        scene = rng.choice(list(plain if start_places and plain else scenes))
        goal = draw_start_place_goal(rng, (scene,)) if start_places and plain else \
            draw_fixture_goal(rng, (scene,)) if scene in FIXTURE_SCENES else \
            draw_goal(rng, blind_share=0.0, scenes=(scene,))
        if max_checks and len(goal.checks) > max_checks:
            passed["more_checks"] += 1
            continue
        if not accepted(goal):
            passed["refused_as_given"] += 1
            continue
        left = skill_part(goal.checks, goal.observation)
        if left is not None:
            return goal, left, passed
        passed["no_prediction"] += 1
    raise RuntimeError(f"no goal rvlab accepts with a prediction in {REDRAWS} draws on {', '.join(scenes)}")


def run_words_bench(draws: int, seed: int, scenes: Sequence[str], per_goal: int, derive: Deriver,
                    progress: Progress | None = None, examples: int = 5, max_checks: int = 0) -> dict[str, Any]:
    """Draw, phrase, derive and judge; the figures and every phrasing's row."""
    rng = random.Random(seed)
    rows: list[dict[str, Any]] = []
    skipped = dict.fromkeys(SKIPPED, 0)
    t0 = time.process_time()
    total, errors, in_a_row = draws * per_goal, 0, 0
    for i in range(draws):
        said: list[Phrasing] = []
        start_places = random.Random(f"{seed}:kind:{i}").random() < START_PLACE_SHARE
        draw_rng = random.Random(f"{seed}:start:{i}") if start_places else rng
        for _ in range(REDRAWS):
            goal, left, passed = draw_judged_goal(draw_rng, scenes, max_checks, start_places)
            skipped = {k: v + passed.get(k, 0) for k, v in skipped.items()}
            said = phrasings(goal, random.Random(f"{seed}:{i}"), per_goal)
            if len(said) == per_goal:
                break
            skipped["too_long"] += 1
        for p in said:
            try:
                d = derive(p, goal.observation)
                in_a_row = 0
            except LLMError as exc:  # a replay that diverged, or a server that refuses, ends it at once
                errors, in_a_row = errors + 1, in_a_row + 1
                if not exc.transient or in_a_row >= FAILED_IN_A_ROW:
                    raise
                d = Derivation([], "none", [f"LLM error: {exc}"])
            j = judge(p.intended, d.checks, goal.observation, left)
            rows.append({"draw": i, **p.to_dict(), "derived": d.checks, "reads": readback(d.checks) if d.checks else "",
                         "origin": d.origin,
                         **j.to_dict(), "problems": d.problems[:3], "selected": d.selected,
                         "llm_calls": d.llm_calls, "tokens": d.tokens, "llm_s": d.llm_s})
            if progress:
                progress(len(rows), total, j.outcome, d.llm_calls)
    wrong = [r for r in rows if r["outcome"] == "wrong"]
    return {"draws": draws, "seed": seed, "scenes": list(scenes), "phrasings_per_goal": per_goal, "max_checks": max_checks,
            "phrasings": len(rows), "skipped_draws": skipped, **tally(rows),
            "llm_calls": sum(r["llm_calls"] for r in rows), "llm_errors": errors,
            "tokens": sum(r["tokens"] for r in rows),
            "llm_s": round(sum(r["llm_s"] for r in rows), 2), "cpu_s": round(time.process_time() - t0, 2),
            "wrong_examples": [{k: r[k] for k in ("text", "scene", "seed", "origin", "intended", "derived", "reads",
                                                  "failed")}
                               for r in wrong[:examples]],
            "results": rows}


def _scenes(text: str) -> list[str]:
    from rvlab.usage import UsageError

    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in names if s not in ALL_SCENES]
    if not names or bad:
        raise UsageError(f"--scenes: {bad[0] if bad else '(empty)'!r} is not a scene goals are drawn on; "
                         f"allowed: a comma list of {', '.join(ALL_SCENES)}")
    return names


def _row(label: str, b: dict[str, Any]) -> str:
    def cell(o: str) -> str:
        share = b[f"{o}_share"]
        return f"{b[o]:>4} {share * 100:5.1f}%" if share is not None else f"{b[o]:>4}     -"
    return f"  {label:24} {b['n']:>5}  " + "  ".join(cell(o) for o in ("meant", "wrong", "refused"))


def print_table(result: dict[str, Any], backend: str, out: Any = None) -> None:
    """The figures as a person reads them: overall, by origin, by predicate kind, by reference; wrong examples."""
    from rvlab.tasks.given import describe_checks

    out = out if out is not None else sys.stdout
    say = lambda line: print(terminal_text(line), file=out)  # noqa: E731  generated text reaches a terminal
    say(f"bench words: {result['phrasings']} phrasings of {result['draws']} drawn goals (seed {result['seed']}, "
        f"scenes {', '.join(result['scenes'])}), backend {backend}"
        + ("" if result.get("rules", True) else ", phrase rules skipped"))
    say(f"  {'':24} {'n':>5}  {'meant':>11}  {'wrong':>11}  {'refused':>11}")
    say(_row("overall", result["overall"]))
    for group in ("origin", "kind", "reference"):
        say(f"by {group}:")
        for label, b in result[f"by_{group}"].items():
            say(_row(label, b))
    say(f"LLM: {result['llm_calls']} calls, {result['tokens']} tokens, {result['llm_s']} s; bench CPU {result['cpu_s']} s")
    for ex in result["wrong_examples"]:
        say(f"wrong ({ex['origin']}, {ex['scene']} seed {ex['seed']}): {ex['text']}")
        say(f"  intended: {describe_checks(ex['intended'])}")
        say(f"  derived:  {describe_checks(ex['derived'])}")
        say(f"  reads:    {ex['reads']}")
        say(f"  fails:    {'; '.join(ex['failed'][:3])}")
    say("(generated from rvlab's own words: necessary, not sufficient; the held-out words suite is the figure "
        "that counts)")


def cmd_bench_words(args: argparse.Namespace, settings: Settings) -> int:
    from rvlab.agents.llm import make_backend
    from rvlab.agents.llm.base import LLMError
    from rvlab.usage import UsageError

    for flag, value, least in (("--draws", args.draws, 1), ("--phrasings", args.phrasings, 1),
                               ("--examples", args.examples, 0), ("--max-checks", args.max_checks, 0)):
        if value < least:
            raise UsageError(f"{flag}: must be at least {least}, got {value}")
    scenes = _scenes(args.scenes)
    try:
        llm = make_backend(settings, lambda line: print(terminal_text(line), file=sys.stderr, flush=True))
    except LLMError as exc:
        print(terminal_text(f"rvlab: error: {exc}"), file=sys.stderr)
        return 1
    tty = sys.stderr.isatty()

    def progress(done: int, total: int, outcome: str, calls: int) -> None:
        if tty or calls or done == total or done % 10 == 0:  # a model call takes long: say each one
            print(f"\rbench words: {done}/{total} ({outcome}{', model' if calls else ''})",
                  end="" if tty and done < total else "\n",
                  file=sys.stderr, flush=True)

    try:
        result = run_words_bench(args.draws, args.draw_seed, scenes, args.phrasings,
                                 derive_with(llm, settings, rules=not args.no_rules), progress, args.examples,
                                 args.max_checks)
    except LLMError as exc:
        print(terminal_text(f"rvlab: error: {exc}"), file=sys.stderr)
        return 1
    finally:
        close = getattr(llm, "close", None)
        if close is not None:
            close()
    result["backend"] = llm.name
    result["rules"] = not args.no_rules
    if args.json:
        print(json.dumps(result))
    else:
        print_table(result, llm.name)
    return 0
