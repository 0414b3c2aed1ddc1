"""Worked examples for the request prompt, chosen by likeness to the person's words from a bank of generated ones.

Why: with two fixed examples (an `on_top` + `near_xy` request and an offset from a selected cube), the small
model writes what those show for requests that need something else: `spacing` where an order was asked, an
order for "don't move A and B", a selector written as a name (`rvlab bench words`, issue 29). Code as Policies
and Voyager show a small model the examples nearest to the task. Here the examples are not written by hand for
any request: they are goals the goal generator draws (rvlab.goals.generate), said the ways a person says them
(rvlab.goals.phrasing), with their checks as the model must write them (an object said by a selector written as
that selector). Their objects are renamed `cube_a`, `cube_b`, ... (`cylinder_a`, ...) so no example names an
object of the scene the request is about: the model copies the form, never the objects.

The bank is a file (`prompts/examples/requests.json`, made by `python -m rvlab.agents.request_examples`) so the
prompts of a recorded session stay byte-identical when the generator changes; a test holds it to the
generator. It is drawn with its own seed (`BANK_SEED`), never the seeds `rvlab bench words` draws with by
default, so the bench does not meet its own goals among the examples.

Likeness is the cosine of TF-IDF vectors over the words and word pairs of the two texts, with object names and
numbers made one token each (a request's objects and figures say nothing of its form); the chosen examples have
different sets of predicates, so two examples show two ways. Only examples whose predicates this scene's
request vocabulary has are offered, and examples drawn on a scene with fixtures only where the scene has
fixtures (no drawer example on a table without one).

API: `similar_examples(request, observation, k)`, `examples_text(request, observation, k)`, `make_bank()`.
"""

from __future__ import annotations

import json
import math
import random
import re
from collections import Counter
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.goals import vocabulary as ck
from rvlab.goals.args import is_number, said_quantity
from rvlab.goals.generate import FIXTURE_SCENES, SCENES, draw_fixture_goal, draw_goal
from rvlab.goals.generate_start_places import draw_start_place_goal
from rvlab.goals.phrasing import phrase
from rvlab.goals.predicates import REGISTRY

__all__ = ["BANK_FILE", "BANK_SEED", "Example", "examples_text", "make_bank", "similar_examples"]

Obs = Mapping[str, Any]
BANK_FILE = "requests.json"
BANK_SEED = 90_001
"""The bank's draws; `rvlab bench words` draws with --seed (default 0), far from this."""
BANK_DRAWS = 3000
START_PLACE_DRAWS = 300
"""Draws of start-place goals (a swap, a place another object leaves, a move closer to one:
rvlab.goals.generate_start_places) added to the bank, from a generator of their own (seed BANK_SEED + 1), so
the bank's other examples stay the ones they were."""
MAX_CHECKS = 2
"""Goals of at most this many checks (one more on a scene with fixtures, whose drawn goals always open or close
something besides): an example longer than an everyday request costs prompt tokens and shows no form the
shorter ones lack."""
_NAME = re.compile(r"\b(?:cube|cylinder)_[a-z]+\b")
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


@dataclass(frozen=True)
class Example:
    """One worked example: the words, and the checks the model should write for them."""
    text: str
    checks: tuple[dict[str, Any], ...]
    fixtures: bool  # drawn on a scene with a drawer or a lidded box

    @property
    def predicates(self) -> frozenset[str]:
        return frozenset(c["check"] for c in self.checks)

    def answer(self) -> dict[str, Any]:
        """The reply the request prompt asks for, as the model should write it for `text`: the checks alone
        (`rvlab.agents.proposal.REQUEST_SCHEMA`), every length and angle with its unit."""
        return {"checks": [_with_units(c) for c in self.checks]}


def _with_units(check: Mapping[str, Any]) -> dict[str, Any]:
    """A check as the request's schema has a model write it: a length or an angle with its unit."""
    pred = REGISTRY.get(str(check.get("check")))
    units = {a.name: a.unit for a in pred.args if a.unit} if pred is not None else {}
    return {k: said_quantity(v, units[k]) if k in units and is_number(v) else v for k, v in check.items()}


# ------------------------------------------------------------------------------------------------ the bank

def _placeholders(names: Sequence[str]) -> dict[str, str]:
    """Scene names -> `cube_a`, `cube_b`, ... and `cylinder_a`, ... in the order given."""
    out: dict[str, str] = {}
    count: Counter[str] = Counter()
    for n in names:
        kind = n.split("_")[0]
        out[n] = f"{kind}_{'abcdefghij'[count[kind]]}"
        count[kind] += 1
    return out


def _renamed(value: Any, names: Mapping[str, str], selectors: Mapping[str, Mapping[str, Any]]) -> Any:
    """A check's value with each object said by a selector written as that selector, the rest renamed."""
    if isinstance(value, str):
        if value in selectors:
            return {k: _renamed(v, names, {}) for k, v in selectors[value].items()}
        return names.get(value, value)
    if isinstance(value, list):
        return [_renamed(v, names, selectors) for v in value]
    if isinstance(value, dict):
        return {k: _renamed(v, names, selectors) for k, v in value.items()}
    return value


def _example(checks: Sequence[Mapping[str, Any]], obs: Obs, rng: random.Random, fixtures: bool) -> Example | None:
    """One phrasing of the goal as an example, or None when it cannot be one (an object said by its colour, which
    a renamed object has not; a selector by colour; a check drawn twice)."""
    if len({json.dumps(c, sort_keys=True) for c in checks}) < len(checks):
        return None  # a check drawn twice: an example says each once
    said = phrase(checks, obs, rng, rng.choice(("name", "selector")))
    if any(r.how == "colour" or (r.selector and "color" in r.selector) for r in said.references.values()):
        return None
    names = _placeholders(list(dict.fromkeys(_NAME.findall(said.text)
                                             + sorted(n for n in obs["objects"] if _NAME.fullmatch(n)))))
    selectors = {n: r.selector for n, r in said.references.items() if r.how == "selector" and r.selector}
    text = _NAME.sub(lambda m: names.get(m.group(0), m.group(0)), said.text)
    renamed = tuple(_renamed(dict(c), names, selectors) for c in said.intended)
    return Example(text, renamed, fixtures)


def make_bank(draws: int = BANK_DRAWS, seed: int = BANK_SEED, start_place_draws: int = START_PLACE_DRAWS
              ) -> list[Example]:
    """Examples from `draws` generated goals of at most MAX_CHECKS checks on every scene and `start_place_draws`
    start-place goals, each text once."""
    rng = random.Random(seed)
    out: dict[str, Example] = {}
    scenes = SCENES + FIXTURE_SCENES
    for i in range(draws):
        scene = scenes[i % len(scenes)]
        goal = draw_fixture_goal(rng, (scene,)) if scene in FIXTURE_SCENES else \
            draw_goal(rng, blind_share=0.0, scenes=(scene,))
        if len(goal.checks) > MAX_CHECKS + (scene in FIXTURE_SCENES):
            continue
        example = _example(goal.checks, goal.observation, rng, scene in FIXTURE_SCENES)
        if example is not None:
            out.setdefault(example.text, example)
    places = random.Random(seed + 1)
    for _ in range(start_place_draws):
        goal = draw_start_place_goal(places)
        if len(goal.checks) > MAX_CHECKS:
            continue
        example = _example(goal.checks, goal.observation, places, False)
        if example is not None:
            out.setdefault(example.text, example)
    return list(out.values())


@lru_cache(maxsize=1)
def _bank() -> tuple[Example, ...]:
    data = json.loads(prompts.load_example_template(BANK_FILE))
    return tuple(Example(e["text"], tuple(e["checks"]), bool(e["fixtures"])) for e in data)


# ------------------------------------------------------------------------------------------------ likeness

def _terms(text: str) -> Counter[str]:
    words = re.findall(r"[a-z]+|<\w+>", _NUMBER.sub(" <n> ", _NAME.sub(" <obj> ", text.lower())))
    return Counter(words + [f"{a} {b}" for a, b in zip(words, words[1:])])


@lru_cache(maxsize=1)
def _index() -> tuple[dict[str, float], tuple[dict[str, float], ...]]:
    bank = _bank()
    terms = [_terms(e.text) for e in bank]
    df = Counter(t for ts in terms for t in ts)
    idf = {t: math.log((1 + len(bank)) / (1 + n)) + 1.0 for t, n in df.items()}
    return idf, tuple(_unit({t: c * idf[t] for t, c in ts.items()}) for ts in terms)


def _unit(v: Mapping[str, float]) -> dict[str, float]:
    norm = math.sqrt(sum(x * x for x in v.values())) or 1.0
    return {t: x / norm for t, x in v.items()}


def _allowed(observation: Obs) -> frozenset[str]:
    vocab = ck.request_vocabulary(observation)
    return frozenset(n for n, p in REGISTRY.items() if p.vocabulary in vocab)


def similar_examples(request: str, observation: Obs, k: int = 2) -> list[Example]:
    """The `k` bank examples most like `request` whose predicates this scene's request prompt lists, each with a
    set of predicates the ones before it do not have."""
    idf, vectors = _index()
    query = _unit({t: c * idf.get(t, 0.0) for t, c in _terms(request).items()})
    allowed, fixtures = _allowed(observation), bool(observation.get("articulated"))
    scored = sorted(((sum(w * vec.get(t, 0.0) for t, w in query.items()), -i, e)
                     for i, (e, vec) in enumerate(zip(_bank(), vectors))
                     if e.predicates <= allowed and e.fixtures <= fixtures), key=lambda s: s[:2], reverse=True)
    chosen: list[Example] = []
    for _, _, e in scored:
        if len(chosen) == k:
            break
        if all(e.predicates != c.predicates for c in chosen):
            chosen.append(e)
    return chosen


def examples_text(request: str, observation: Obs, k: int = 2) -> str:
    """The prompt's section of examples like the request (empty when the bank has none for this scene)."""
    chosen = similar_examples(request, observation, k)
    if not chosen:
        return ""
    lines = [f"Request: {prompts.one_line(e.text, 400)}\n{json.dumps(e.answer())}" for e in chosen]
    return ("\n\n## Requests like this one, answered (generated examples; their objects are not in this scene)\n"
            + "\n".join(lines))


def _write_bank() -> None:
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "prompts" / "examples" / BANK_FILE
    bank = make_bank()
    path.write_text(json.dumps([{"text": e.text, "checks": list(e.checks), "fixtures": e.fixtures} for e in bank],
                               indent=0) + "\n")
    print(f"{len(bank)} examples -> {path}")


if __name__ == "__main__":
    _write_bank()
