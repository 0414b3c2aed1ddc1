"""Phrase rules read off the predicates' own wordings: every template a predicate class says itself with
(`GoalPredicate.phrasings`, which rvlab.goals.phrasing fills to say a goal) read back into that predicate's check.

"arrange cube_blue and the red cube by increasing y, neighbours at least 5 cm apart along it", "space A, B and C
8 cm apart along the x axis, in that order", "open the drawer at least 80% of the way", "turn cube_red by 90
degrees": a clause that is exactly one of those wordings, with objects said as the other rules say them (a
name, a colour and kind, a referring phrase read whole), becomes the check the wording was made from.

Why read the templates and not write more rules: a predicate's words live on its class (ManiSkill's one class
per task; issue 28), so the wordings the generator says, the read-back and the rules that read them are one
fact; a predicate added with its phrasings is read with no rule of its own. Why only after the hand-written
rules (rvlab.goals.phrases.requests.read_clause): those read looser forms and hold conventions of their own
(a spot said without a height rests on the table); this reader reads a template whole or nothing, as every
rule does, and a clause two templates read as different checks is left to the model.

What it is not: the wordings are rvlab's own, so reading them all is necessary, not sufficient (rvlab bench
words says so); the held-out words suite stays the figure that counts.

API: `template_clause(text, obs, one, many)`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Mapping

from rvlab.goals import vocabulary as ck
from rvlab.goals.args import Arg
from rvlab.goals.goal import known_objects
from rvlab.goals.phrases.clauses import Clause, keeps_rest
from rvlab.goals.phrases.relational import UNIT_WORDS, length_m
from rvlab.goals.predicates import REGISTRY, GoalPredicate

__all__ = ["template_clause"]

Obs = Mapping[str, Any]
One = Callable[[str, list], "str | None"]
"""A phrase -> the one object it names, each referring phrase read added to the list ('the cube nearest to X =
cube_red')."""
Many = Callable[[str, list], "list[str] | None"]
"""A phrase -> the objects it names, likewise."""

SKIPPED = frozenset({"unchanged"})
"""Read by the guard rule (rvlab.goals.phrases.order.kept_clause), which builds one `unchanged` for the whole
request: a guard is no check of its own clause."""
_FIELD = re.compile(r"\{(\w+)(?:\[(-?\d+)\])?(?::(\w+))?\}")
_PAIR = re.compile(r"\{(\w+)\} and \{(\w+)\}")
"""Two objects said one after the other ("swap {a} and {b}"), which a person also says as one plural phrase
("swap the red and blue cubes"): such a template is also read with the pair as one list of exactly two."""
_NUM = r"-?\d+(?:\.\d+)?"
_NUMS = rf"{_NUM}(?:\s*,\s*{_NUM}){{1,2}}"
_POINT_FORMS = (r"\(\s*{numbers}\s*\)", r"{numbers}", rf"x\s*{_NUM}\s*,\s*y\s*{_NUM}(?:\s*,\s*z\s*{_NUM})?")
"""How a point is typed: '(0.5, 0.1)', '0.5, 0.1', 'x 0.5, y 0.1' (rvlab.goals.phrasing says each)."""


@dataclass(frozen=True)
class _Template:
    pred: GoalPredicate
    form: str
    pattern: re.Pattern[str]
    fields: tuple[tuple[str, str, int | None, str], ...]  # (group, argument, list index, spec)


def _group_pattern(pred: GoalPredicate, arg: Arg, spec: str, group: str) -> str:
    """What one field of a template matches: objects as any words (resolved after), numbers in a person's units,
    words by the class's own values."""
    if spec in pred.phrasing_values:
        words = sorted({w for ways in pred.phrasing_values[spec].values() for w in ways}, key=len, reverse=True)
        return rf"(?P<{group}>{'|'.join(re.escape(w) for w in words)})"
    if spec == "cm":
        return rf"(?P<{group}>\d+(?:\.\d+)?\s*(?:{UNIT_WORDS}))"
    if spec in ("xy", "xyz"):
        forms = [f.replace("{numbers}", _NUMS) for f in _POINT_FORMS]
        return "(?:" + "|".join(f"(?P<{group}_{i}>{f})" for i, f in enumerate(forms)) + ")"
    if spec == "axis" or (arg.kind == "axis" and not spec):
        return rf"(?:the\s+)?(?P<{group}>[xyz])(?:\s+axis)?"
    if spec == "pct":
        return rf"(?P<{group}>\d+(?:\.\d+)?)\s*(?:%|\s+percent)"
    if spec == "deg":
        return rf"(?P<{group}>{_NUM})\s+degrees"
    if spec == "num" or arg.kind == "number":
        return rf"(?P<{group}>{_NUM})"
    if arg.kind == "fixture":
        return rf"the\s+(?P<{group}>[a-z0-9_]+)"
    return rf"(?P<{group}>.+?)"


def _compiled(pred: GoalPredicate, form: str, text: str) -> _Template | None:
    """One template as a whole-clause pattern; None when it names a field its class has no argument for (the
    placement templates are shared by `at` and `near_xy`, each taking the ones of its own point)."""
    args = {a.name: a for a in pred.args}
    parts, fields, last = [], [], 0
    for i, m in enumerate(_FIELD.finditer(text)):
        name, index, spec = m.group(1), m.group(2), m.group(3) or ""
        if spec == "pair":  # two object arguments as one plural phrase (`_pair_forms`)
            parts.append(r"\s+".join(re.escape(w) for w in text[last:m.start()].split(" ")))
            parts.append(rf"(?P<f{i}>.+?)")
            fields.append((f"f{i}", name, None, spec))
            last = m.end()
            continue
        if name not in args:
            return None
        parts.append(r"\s+".join(re.escape(w) for w in text[last:m.start()].split(" ")))
        group = f"f{i}"
        parts.append(_group_pattern(pred, args[name], spec, group))
        fields.append((group, name, None if index is None else int(index), spec))
        last = m.end()
    parts.append(r"\s+".join(re.escape(w) for w in text[last:].split(" ")))
    return _Template(pred, form, re.compile("".join(parts)), tuple(fields))


@lru_cache(maxsize=1)
def _templates() -> tuple[_Template, ...]:
    out = []
    for pred in REGISTRY.values():
        if pred.name in SKIPPED:
            continue
        for form, texts in pred.phrasings.items():
            texts = tuple(texts) + _pair_forms(pred, texts)
            out.extend(t for t in (_compiled(pred, form, text) for text in texts) if t is not None)
    return tuple(out)


def _pair_forms(pred: GoalPredicate, texts: tuple[str, ...]) -> tuple[str, ...]:
    """Each template saying two single objects as "{a} and {b}", with the two as one field (`{a__b:pair}`)."""
    kinds = {a.name: a.kind for a in pred.args}
    out = []
    for text in texts:
        m = _PAIR.search(text)
        if m and kinds.get(m[1]) == kinds.get(m[2]) == "object":
            out.append(text[:m.start()] + "{" + f"{m[1]}__{m[2]}:pair" + "}" + text[m.end():])
    return tuple(out)


def _number_of(words: str, spec: str, pred: GoalPredicate, arg: Arg) -> Any:
    if spec in pred.phrasing_values:
        return next(v for v, ways in pred.phrasing_values[spec].items() if words in ways)
    if spec == "cm":
        m = re.fullmatch(rf"(\d+(?:\.\d+)?)\s*({UNIT_WORDS})", words)
        return length_m(m.group(1), m.group(2)) if m else None
    if spec == "pct":
        return round(float(words) / 100, 4)
    if spec == "deg":
        return round(math.radians(float(words)), 4)
    if arg.kind == "axis" or spec == "axis":
        return words
    return float(words)


def _form_value(form: str, args: Mapping[str, Arg]) -> tuple[str, Any] | None:
    """A form's fixed argument ("axis=y" -> ('axis', 'y'), "frac=0.5" -> ('frac', 0.5)); None for the others."""
    if "=" not in form:
        return None
    name, value = form.split("=", 1)
    return (name, float(value)) if args[name].kind == "number" else (name, value)


def _read(t: _Template, m: re.Match[str], obs: Obs, one: One, many: Many, said: list[str]
          ) -> dict[str, Any] | None:
    """The check a matched template says, its objects resolved; None when a part names no object it can hold,
    a list's first or last is not that list's, or the check is not valid on this scene."""
    args = {a.name: a for a in t.pred.args}
    check: dict[str, Any] = {"check": t.pred.name}
    picks: list[tuple[str, int, str]] = []
    for group, name, index, spec in t.fields:
        words = next((m[g] for g in (group, *(f"{group}_{i}" for i in range(3))) if g in m.re.groupindex and m[g]),
                     None)
        if words is None:
            return None
        if spec == "pair":  # "the red and blue cubes": exactly two objects, in the order said
            pair = many(words, said)
            if pair is None or len(pair) != 2:
                return None
            for part, value in zip(name.split("__"), pair):
                if part in check and check[part] != value:
                    return None
                check[part] = value
            continue
        arg = args[name]
        if spec in ("xy", "xyz"):
            value: Any = [float(v) for v in re.findall(_NUM, words)]
            if len(value) != len(spec):
                return None
        elif arg.kind in ("object", "objects", "object_or_objects") and not spec:
            if arg.kind == "object":
                value = "box" if arg.box and re.fullmatch(r"(?:the\s+)?box", words) else one(words, said)
            else:
                value = many(words, said)
                value = value[0] if arg.kind == "object_or_objects" and value and len(value) == 1 else value
            if value is None:
                return None
            if index is not None:  # a list's first or last, said apart: checked against the list
                picks.append((name, index, value if isinstance(value, str) else ""))
                continue
        elif arg.kind == "fixture":
            value = words if words in (obs.get("articulated") or {}) else None
            if value is None:
                return None
        else:
            value = _number_of(words, spec, t.pred, arg)
            if value is None:
                return None
        if name in check and check[name] != value:
            return None
        check[name] = value
    fixed = _form_value(t.form, args)
    if fixed is not None:
        check[fixed[0]] = fixed[1]
    elif t.form and t.form[-1] in "+-":  # "b+": said of several objects, "objs-" of one
        value = check.get(t.form[:-1])
        count = len(value) if isinstance(value, list) else 1
        if (count > 1) != (t.form[-1] == "+"):
            return None
    for name, index, value in picks:
        listed = check.get(name)
        if not isinstance(listed, list) or not value or listed[index] != value:
            return None
    if any(a.required and a.name not in check for a in t.pred.args):
        return None
    for a in t.pred.args:
        if a.name not in check and a.default is not None:
            check[a.name] = a.default
    names = known_objects(obs) + list(obs.get("articulated") or {})
    valid, problems = ck.validate_checks([check], names)
    return dict(valid[0]) if not problems and len(valid) == 1 else None


def template_clause(text: str, obs: Obs, one: One, many: Many) -> Clause | None:
    """One clause (normalised by clauses.request_text) read whole by the predicates' own wordings; None when no
    template reads it or two read it as different checks."""
    readings: dict[str, tuple[dict[str, Any], list[str]]] = {}
    for t in _templates():
        m = t.pattern.fullmatch(text)
        said: list[str] = []
        check = None if m is None else _read(t, m, obs, one, many, said)
        if check is not None:
            readings.setdefault(repr(sorted(check.items())), (check, said))
    if len(readings) != 1:
        return None
    ((check, said),) = readings.values()
    return Clause((check,), (), keeps_rest([check]), said=tuple(said))

