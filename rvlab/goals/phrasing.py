"""Generated phrasings: a drawn goal said the ways a person says it, each phrasing carrying the goal's own checks
as its judge.

Why: rvlab turns words into checks by the phrase rules or a small model, and a wrong-but-valid derivation is
verified as wrong without a word (issue 29). A failure seen on the held-out words suite may be fixed only after
a generated test shows the same gap, so the phrasings must come from a generator, not from the suite: here a
goal drawn by rvlab.goals.generate (its checks true in a witness end state) is said with its objects by name,
by colour and kind ("the red cube") or by a selector the start scene makes unique ("the cube nearest to the
box"), each check by one of its predicate's own wordings (`GoalPredicate.phrasings`: the words live on the
classes, this module only fills and joins them), the clauses in a drawn order with drawn connectives, and
"everything else stays" said or left implicit where the goal's `unchanged` check is exactly that, a clause
after a strong connective naming the one object the clause before named as "it" ("..., then lift it"), and a
clause that moves one object sometimes taking it first ("grab the red cube and put it in the box"): a person
refers back, and each piece of a request is read on its own (rvlab.goals.phrases.clauses). Seeded and
deterministic: the same rng gives the same phrasings.

Templates (`GoalPredicate.phrasings`, a class's own data beside its `words`, which the read-back and every
recorded prompt keep): by form, "" always, "arg=v" when the argument is v, "arg+" when it names several
objects, "arg-" one, "rest" for an `unchanged` that excepts exactly what the goal moves; `{arg}` an object by
its reference, `{arg[0]}` a list's first, `{arg:cm}` a length, `{arg:xy}` a point, `{arg:key}` the class's
`phrasing_values[key]` words for the value. A template is used only where it names every argument that is not
its default and none that is absent, so what is said is what is checked.

What it is not: the wordings are rvlab's own, so a derivation that reads them all is necessary, not sufficient;
the held-out words suite stays the figure that counts (rvlab bench words says so).

API: `references(name, obs)`, `phrase(checks, obs, rng, prefer=None)`, `phrasings(goal, rng, k)`.
"""

from __future__ import annotations

import math
import random
import re
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from rvlab.goals.constraints import FixedPoint
from rvlab.goals.generate import DrawnGoal
from rvlab.goals.phrases.clauses import PRONOUN, referents
from rvlab.goals.predicates import REGISTRY, GoalPredicate, moved_objects
from rvlab.goals.predicates_relational import RelativePoint
from rvlab.goals.selectors import SelectorError, resolve

__all__ = ["MAX_CHARS", "WAYS", "Phrasing", "Reference", "phrase", "phrasings", "references"]

Obs = Mapping[str, Any]
WAYS = ("name", "colour", "selector")
"""How a phrasing refers to an object: its scene name, its colour and kind, or a selector of the start scene."""
NOUNS = {"box": ("cube", "block"), "cylinder": ("cylinder",)}
"""An observation's shape -> the nouns a person calls such an object. The phrase rules' table of nouns
(rvlab.goals.phrases.relational.KIND_WORDS) reads each of these as that shape; the generator keeps its own list so
that it says what people say rather than echo what the rules already know."""
SELECTOR_PHRASES = {"nearest": ("the {kind} nearest to {to}", "the {kind} closest to {to}"),
                    "furthest": ("the {kind} furthest from {to}", "the {kind} farthest from {to}"),
                    "leftmost": ("the leftmost {kind}", "the {kind} furthest to the left"),
                    "rightmost": ("the rightmost {kind}", "the {kind} furthest to the right"),
                    "top": ("the {kind} on top",)}
"""A selector said (rvlab.goals.selectors.words is its one plain reading; these are a person's ways)."""
MAX_CHARS = 400
"""The longest phrasing made: a person types no longer request (and the request prompt cuts one at 500
characters, so a longer one would be judged on words the deriver never saw)."""
CONNECTIVES = ("and", "then", "sentences", "semicolons")
POLITE = ("", "", "please ", "could you ", "can you ", "I'd like you to ")
ENDS = ("", "", ".", "!")
_FIELD = re.compile(r"\{(\w+)(?:\[(-?\d+)\])?(?::(\w+))?\}")


@dataclass(frozen=True)
class Reference:
    """One way to say one object: its text, how (`WAYS`), and the selector it stands for (how == "selector")."""
    name: str
    text: str
    how: str
    selector: Mapping[str, Any] | None = None


@dataclass
class Phrasing:
    """A goal in words, with the goal's checks (the judge, never shown to the deriver)."""
    text: str
    intended: list[dict[str, Any]]
    scene: str
    seed: int
    references: dict[str, Reference] = field(default_factory=dict)  # object -> how this phrasing says it
    rest_said: bool | None = None  # "everything else stays": said, left implicit, or None (no such check)
    connective: str = "and"
    unsaid: list[int] = field(default_factory=list)  # intended checks left implicit (what stays, on the table)

    @property
    def kinds(self) -> list[str]:
        """The predicates of the intended checks, each once, in order."""
        return list(dict.fromkeys(c["check"] for c in self.intended))

    @property
    def ways(self) -> list[str]:
        """How this phrasing refers to objects (each way once, in WAYS order)."""
        used = {r.how for r in self.references.values()}
        return [w for w in WAYS if w in used]

    def to_dict(self) -> dict[str, Any]:
        return {"text": self.text, "intended": self.intended, "scene": self.scene, "seed": self.seed,
                "references": {n: {"text": r.text, "how": r.how} for n, r in self.references.items()},
                "rest_said": self.rest_said, "connective": self.connective, "unsaid": self.unsaid,
                "kinds": self.kinds, "ways": self.ways}


# ------------------------------------------------------------------------------------------- referring to objects

def _kind(o: Mapping[str, Any]) -> str:
    return "cylinder" if o.get("shape") == "cylinder" else "cube"


def references(name: str, obs: Obs) -> list[Reference]:
    """Every way to say `name` in this start scene that names it alone: its name; its colour and noun when no
    other object shares both; each selector (nearest to / furthest from another object, the box or the robot,
    leftmost, rightmost, on top; of its kind or of any object) that rvlab.goals.selectors resolves to it."""
    objects = obs.get("objects") or {}
    o = objects[name]
    out = [Reference(name, name, "name")]
    shape = o.get("shape", "box")
    nouns = tuple(w for w in NOUNS.get(shape, ()) if w not in objects) or ("object",)  # no noun that is a name here
    twins = [n for n, p in objects.items() if p.get("color") == o.get("color") and p.get("shape", "box") == shape]
    if twins == [name] and o.get("color"):
        out += [Reference(name, f"the {o['color']} {noun}", "colour") for noun in nouns]
    targets = [n for n in objects if n != name] + (["box"] if obs.get("box") else []) + ["robot"]
    for kind in (_kind(o), "object"):
        sels: list[dict[str, Any]] = [{"select": how, "to": to, "kind": kind} for how in ("nearest", "furthest")
                                      for to in targets]
        sels += [{"select": how, "kind": kind} for how in ("leftmost", "rightmost", "top")]
        for sel in sels:
            try:
                if resolve(sel, obs) != name:
                    continue
            except SelectorError:
                continue
            to = sel.get("to")
            said = "the box" if to == "box" else "the robot" if to == "robot" else to
            out += [Reference(name, t.format(kind=noun, to=said), "selector", sel)
                    for t in SELECTOR_PHRASES[sel["select"]] for noun in (nouns if kind != "object" else ("object",))]
    return out


def _choose_references(names: Sequence[str], obs: Obs, rng: random.Random, prefer: str | None
                       ) -> dict[str, Reference]:
    """One reference per object: the preferred way where the scene allows it, else a drawn one."""
    out = {}
    for n in names:
        ways = references(n, obs)
        pool = [r for r in ways if r.how == prefer] if prefer else []
        if not pool:
            by_how = sorted({r.how for r in ways}, key=WAYS.index)
            how = rng.choice(by_how)
            pool = [r for r in ways if r.how == how]
        out[n] = rng.choice(pool)
    return out


# ------------------------------------------------------------------------------------------------ saying a check

def _and(parts: Sequence[str]) -> str:
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + f" and {parts[-1]}"


def _num(v: float) -> str:
    return f"{round(float(v), 4):g}"


def _length(v: float, rng: random.Random) -> str:
    cm = round(float(v) * 100, 2)
    ways = [f"{cm:g} cm", f"{cm:g}cm", f"{cm:g} centimetres"]
    if abs(cm * 10 - round(cm * 10)) < 1e-9:
        ways.append(f"{round(cm * 10):d} mm")
    return rng.choice(ways)


def _point(v: Sequence[float], rng: random.Random) -> str:
    nums = [_num(x) for x in v]
    ways = [f"({', '.join(nums)})", ", ".join(nums), ", ".join(f"{a} {n}" for a, n in zip("xyz", nums))]
    return rng.choice(ways)


def _value(pred: GoalPredicate, arg: str, spec: str, a: Mapping[str, Any], refs: Mapping[str, Reference],
           rng: random.Random, index: int | None) -> str:
    """One template field filled: objects by their references, numbers in a person's units, words by value."""
    value = a[arg]
    if spec in pred.phrasing_values:
        return rng.choice(pred.phrasing_values[spec][str(value)])
    if spec == "cm":
        return _length(value, rng)
    if spec in ("xy", "xyz"):
        return _point(value, rng)
    if spec == "axis":
        return rng.choice((str(value), f"the {value} axis"))
    if spec == "pct":
        pct = round(float(value) * 100, 1)
        return rng.choice((f"{pct:g}%", f"{pct:g} percent"))
    if spec == "deg":
        return f"{math.degrees(float(value)):.0f} degrees"
    if spec == "num":
        return _num(value)
    kinds = {x.name: x.kind for x in pred.args}
    if kinds.get(arg) == "fixture":
        return f"the {value}"
    if kinds.get(arg) not in ("object", "objects", "object_or_objects"):
        return _num(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)
    names = value if isinstance(value, list) else [value]
    if index is not None:
        names = [names[index]]
    said = ["the box" if n == "box" else refs[n].text if n in refs else str(n) for n in names]
    return _and(said)


def _form_holds(form: str, a: Mapping[str, Any]) -> bool:
    """A form's condition on the arguments: "" always, "arg=v" equal, "arg+" several objects, "arg-" one."""
    if form == "":
        return True
    if "=" in form:
        arg, want = form.split("=", 1)
        have = a.get(arg)
        if isinstance(have, (int, float)) and not isinstance(have, bool):
            return abs(float(have) - float(want)) < 1e-9
        return str(have) == want
    arg, sign = form[:-1], form[-1]
    value = a.get(arg)
    n = len(value) if isinstance(value, list) else (0 if value is None else 1)
    return n > 1 if sign == "+" else n == 1


def templates(pred: GoalPredicate, a: Mapping[str, Any], rest: bool = False) -> list[str]:
    """The predicate's templates that say these arguments: from every form that holds ("rest" alone when
    asked), each naming only arguments that are there and every argument that is not its default (a form's
    condition says its argument; the tolerance is never said)."""
    present = {x.name for x in pred.args if a.get(x.name) is not None and x.name != "tol"}
    matter = {x.name for x in pred.args if x.name in present and a.get(x.name) != x.default}
    out = []
    for form, texts in pred.phrasings.items():
        if (form == "rest") != rest or not (rest or _form_holds(form, a)):
            continue
        said_by_form = {re.split(r"[=+-]", form)[0]} if form and not rest else set()
        for t in texts:
            fields = {m.group(1) for m in _FIELD.finditer(t)}
            if rest or (fields <= present and matter <= fields | said_by_form):
                out.append(t)
    return out


def clause(check: Mapping[str, Any], refs: Mapping[str, Reference], rng: random.Random, rest: bool = False
           ) -> tuple[str, bool]:
    """One check in words, and whether it starts with its verb ("put X ..." rather than "X goes ..."): a drawn
    template of its predicate filled in; its `words` with names when the predicate has none for these arguments."""
    pred = REGISTRY[check["check"]]
    pool = templates(pred, check, rest)
    if not pool:
        return pred.words(check), True
    t = rng.choice(pool)
    return _FIELD.sub(lambda m: _value(pred, m.group(1), m.group(3) or "", check, refs, rng,
                                       None if m.group(2) is None else int(m.group(2))), t), not t.startswith("{")


# ---------------------------------------------------------------------------------------------- a whole request

def _named(checks: Sequence[Mapping[str, Any]], obs: Obs) -> list[str]:
    """The movable objects the checks name, in first-mention order."""
    objects = obs.get("objects") or {}
    out: list[str] = []
    for c in checks:
        pred = REGISTRY[c["check"]]
        for x in pred.args:
            if x.kind in ("object", "objects", "object_or_objects"):
                v = c.get(x.name)
                for n in v if isinstance(v, list) else [v]:
                    if n in objects and n not in out:
                        out.append(n)
    return out


def _is_rest(c: Mapping[str, Any], moved: Sequence[str]) -> bool:
    return c["check"] == "unchanged" and not c.get("objs") and bool(moved) and set(c.get("except") or []) == set(moved)


def _placed_on_table(obj: str, goals: Sequence[Mapping[str, Any]], obs: Obs) -> bool:
    """Does a goal check put `obj` at a spot of the table, at any height (a point, a relation), so that a
    person saying it means "on the table" without a word ("move it 5 cm to the left")?"""
    return any(isinstance(k, (FixedPoint, RelativePoint)) and k.obj == obj and getattr(k, "z", None) is None
               for c in goals for k in REGISTRY[c["check"]].constraints(c, obs, 0))


def _join(parts: list[str], style: str) -> str:
    if len(parts) == 1:
        return parts[0]
    if style == "then":
        return ", then ".join(parts)
    if style == "sentences":
        return ". ".join(parts)
    if style == "semicolons":
        return "; ".join(parts)
    return _and(parts)


PRONOUN_SHARE = 0.5
"""Of the clauses that can: said with "it" for the one object the clause before named."""


TAKE_SHARE = 0.15
"""Of the clauses that move one object: said as taking it first ("grab the red cube and put it in the box")."""
TAKES = ("pick up", "grab", "take")


def _taken_first(text: str, check: Mapping[str, Any], refs: Mapping[str, Reference], rng: random.Random) -> str:
    """The clause said as taking its one moved object first, then what to do with "it", for TAKE_SHARE of the
    clauses whose check moves exactly one object and names it once; the clause as it is otherwise."""
    moved = moved_objects([check])
    if len(moved) != 1 or moved[0] not in refs or PRONOUN.search(text):
        return text
    ref = refs[moved[0]].text
    found = list(re.finditer(rf"(?<![\w]){re.escape(ref)}(?![\w])('s)?", text))
    if len(found) != 1 or found[0].group(1) or rng.random() >= TAKE_SHARE:
        return text
    return f"{rng.choice(TAKES)} {ref} and {text[:found[0].start()]}it{text[found[0].end():]}"


def _referred_back(texts: list[str], checks: list[Mapping[str, Any]], refs: Mapping[str, Reference],
                   rng: random.Random) -> list[str]:
    """Each clause (after the first) that names the one object the clause before it named says it as "it" (or
    "its" before "'s") for PRONOUN_SHARE of them: "put cube_red in the box, then lift it". Never in a clause
    that holds a pronoun of its own ("keep X where it is")."""
    out = list(texts)
    for i in range(1, len(texts)):
        before = referents([checks[i - 1]])  # as rvlab.agents.words reads it back: one object or fixture named
        if len(before) != 1 or before[0] not in refs or PRONOUN.search(texts[i]) \
                or before[0] not in _named([checks[i]], {"objects": refs}):
            continue
        said = re.search(rf"(?<![\w]){re.escape(refs[before[0]].text)}(?![\w])('s)?", texts[i])
        if said is None or rng.random() >= PRONOUN_SHARE:
            continue
        out[i] = texts[i][:said.start()] + ("its" if said.group(1) else "it") + texts[i][said.end():]
    return out


def phrase(checks: Sequence[Mapping[str, Any]], obs: Obs, rng: random.Random, prefer: str | None = None,
           scene: str = "", seed: int = 0) -> Phrasing:
    """One way to say the checks (normalised) in this start scene; `prefer` a way to refer to objects (WAYS)."""
    intended = [dict(c) for c in checks]
    refs = _choose_references(_named(intended, obs), obs, rng, prefer)
    moved = moved_objects(intended)
    goals = [c for c in intended if REGISTRY[c["check"]].goal]
    rng.shuffle(goals)
    guards = [c for c in intended if not REGISTRY[c["check"]].goal]
    guards.sort(key=lambda c: c["check"] == "unchanged")  # what rests on the table first, what stays last
    rest_said: bool | None = None
    unsaid: list[int] = []
    said = [(*clause(c, refs, rng), c) for c in goals]
    for c in guards:
        if _is_rest(c, moved):
            rest_said = rng.random() < 0.5
            if rest_said:
                said.append((*clause(c, refs, rng, rest=True), c))
                continue
        elif not (c["check"] == "on_table" and _placed_on_table(c["obj"], goals, obs) and rng.random() < 0.5):
            said.append((*clause(c, refs, rng), c))
            continue
        unsaid.append(intended.index(c))
    verb_led = [i for i, (_, verb, _) in enumerate(said) if verb]
    if verb_led and verb_led[0]:  # a request starts with what to do ("please the cube goes ..." is no sentence)
        said.insert(0, said.pop(verb_led[0]))
    style, polite = rng.choice(CONNECTIVES), rng.choice(POLITE)
    texts = [_taken_first(t, c, refs, rng) if verb else t for t, verb, c in said]
    if style != "and":  # a clause after a strong connective may refer back to the one object of the one before
        texts = _referred_back(texts, [c for _, _, c in said], refs, rng)
    text = (polite if verb_led else "") + _join(texts, style) + rng.choice(ENDS)
    return Phrasing(text, intended, scene, seed, refs, rest_said, style, sorted(unsaid))


def phrasings(goal: DrawnGoal, rng: random.Random, k: int = 3, max_chars: int = MAX_CHARS) -> list[Phrasing]:
    """Up to `k` different phrasings of a drawn goal, each preferring the next of WAYS (from a drawn one) to
    refer to its objects, none longer than `max_chars` (none at all for a goal too long to say so)."""
    out: list[Phrasing] = []
    seen: set[str] = set()
    start = rng.randrange(len(WAYS))
    for i in range(4 * k):
        if len(out) >= k:
            break
        p = phrase(goal.checks, goal.observation, rng, WAYS[(start + i) % len(WAYS)], goal.scene, goal.seed)
        if p.text not in seen and len(p.text) <= max_chars:
            seen.add(p.text)
            out.append(p)
    return out
