"""The predicate registry: one registered class per predicate of the goal vocabulary (ManiSkill's registered
tasks are the model).

Why one class each: a predicate's meaning used to be spread over the critic, the decomposition, the repair
and the curriculum. Each class here owns all of it: its arguments (`args`, from which validation, defaults,
the prompt vocabulary and the JSON schema follow), the extra validation its arguments need, `evaluate(pre,
post)` (a named result with the measured numbers, measured by rvlab.goals.geometry), which objects it moves,
which objects it involves, and the constraint it puts on the final state declared as data
(rvlab.goals.constraints), which the solver reads without knowing the predicate. `tightened` is the same
check with margins, which the solver plans against so the robot's millimetres do not decide the outcome.

API: `REGISTRY` (name -> predicate instance), `normalize(check, objects)`, `evaluate(check, pre, post)`,
`CheckResult`; `skill_words(kinds)` and `fitting_examples(checks)`, each class's words for a stored skill and
the planner's example that fits it, read through the registry (agents.naming, agents.planner). Inside the core a check is a typed `rvlab.goals.check.Check` (parsed once where a task enters);
its `to_dict()` is the normalised dict of the files', prompts' and recordings' shape.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Collection, Iterable, Mapping

from rvlab.goals import geometry as geo
from rvlab.goals.args import DEFAULT_TOL, MAX_TOL, Arg, check_arg, tol_arg
from rvlab.textsafe import echo
from rvlab.goals.constraints import (Aligned, AtHeight, Constraint, FixedPoint, Inside, Kept, Offset, OnTable,
                                     Ordered, Raised, RestsOn)

__all__ = ["ALIASES", "CheckResult", "GoalPredicate", "REGISTRY", "SkillWords", "evaluate", "evaluate_normalised",
           "fitting_examples", "moved_objects", "named_point", "normalize", "register", "skill_words"]

Obs = Mapping[str, Any]
Args = Mapping[str, Any]
"""A check as `normalize` returns it (its name under "check", every argument with its default filled in)."""
Measure = Callable[[dict[str, Any], Obs, Obs], "tuple[bool, str, dict[str, Any]]"]
ALIASES = {"predicate": "check", "type": "check", "object": "obj", "objects": "objs"}
PLAN_MARGIN = 0.01
"""How far past a minimum (an order's gap, a lift's height) the solver plans, and how much of a tolerance it
keeps in reserve, so physics' millimetres do not decide a check."""


@dataclass
class CheckResult:
    name: str
    passed: bool
    detail: str
    measured: dict[str, Any]
    check: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "passed": self.passed, "detail": self.detail, "measured": self.measured,
                "check": self.check}


@dataclass(frozen=True)
class SkillWords:
    """A predicate's words for a skill verified on a goal that holds it (agents.naming): the verb of a generic
    name (`stack` -> stack_cubes), the phrase of a generic description, and its rank among the predicates'
    words. The lowest rank a goal holds gives the name (a tower with spacing is still a stack); the phrases
    are listed by rank. Why a rank and not the goal's order: a name says the most telling thing a skill does,
    whichever check the writer of the goal put first."""
    verb: str
    phrase: str
    rank: int


def _names(value: Any) -> list[str]:
    return [v for v in (value if isinstance(value, list) else [value]) if isinstance(v, str)]


class GoalPredicate:
    """Base of every registered predicate; subclasses set the class attributes and `constraints`."""

    name: ClassVar[str]
    args: ClassVar[tuple[Arg, ...]]
    doc: ClassVar[str]
    goal: ClassVar[bool] = True  # asks for a change (False for guards such as `unchanged`)
    moves: ClassVar[tuple[str, ...]] = ()  # argument names whose objects the task moves
    measure: ClassVar[Measure]
    vocabulary: ClassVar[str] = "basic"  # which prompt vocabulary lists it (agents.checks.vocabulary_text)
    naming: ClassVar[SkillWords | None] = None  # its words for a stored skill's name and description (None: none)
    example: ClassVar[str] = ""  # the planner's example (prompts/examples/<name>.py) that fits it ("": none)
    row_example: ClassVar[str] = ""  # the example that fits it when the goal moves two or more objects
    # other ways a person says it beside `words`: templates by form, filled by rvlab.goals.phrasing (its docstring)
    phrasings: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    phrasing_values: ClassVar[Mapping[str, Mapping[str, tuple[str, ...]]]] = {}  # `{arg:key}`: key's words for a value

    def signature(self) -> str:
        parts = [a.name if a.required else f"{a.name}={a.default}" for a in self.args]
        return f"{self.name}({', '.join(parts)})"

    def extra_problems(self, a: Mapping[str, Any]) -> list[str]:
        """Problems the arguments have together (each argument alone is checked by its `Arg`)."""
        return []

    def moved(self, a: Mapping[str, Any]) -> list[str]:
        return [n for arg in self.moves for n in _names(a.get(arg))]

    def involved(self, a: Mapping[str, Any], obs: Obs) -> list[str]:
        """Every object whose final place this check reads."""
        return [n for arg in self.args if arg.kind in ("object", "objects", "object_or_objects")
                for n in _names(a.get(arg.name))]

    def constraints(self, a: Mapping[str, Any], obs: Obs, source: int) -> list[Constraint]:
        raise NotImplementedError

    def named_point(self, a: Mapping[str, Any]) -> tuple[float, ...] | None:
        """The target point the check writes out in its own numbers ((x, y) or (x, y, z)), read without a scene;
        None for a check that names none (a relation's point is computed from the scene: its constraint).
        Why: a learned skill is re-targeted by matching its defaults against its learned task's points
        (agents.skill_cover), where no start observation of that task is at hand."""
        return None

    def words(self, a: Mapping[str, Any]) -> str:
        """The check as a person says it (rvlab.goals.readback joins a goal's into one sentence)."""
        return f"{self.name}({', '.join(f'{k}={v}' for k, v in a.items() if k not in ('check', 'tol'))})"

    def tightened(self, a: Mapping[str, Any]) -> dict[str, Any]:
        """The check the solver plans against: tolerances halved (a reserve for the robot's error)."""
        out = dict(a)
        if "tol" in out:
            out["tol"] = float(out["tol"]) / 2
        return out

    def evaluate(self, a: Mapping[str, Any], pre: Obs, post: Obs) -> CheckResult:
        passed, detail, measured = type(self).measure(dict(a), pre, post)
        return CheckResult(self.name, bool(passed), f"{self.name}: {detail}", measured, dict(a))


REGISTRY: dict[str, GoalPredicate] = {}


def moved_objects(checks: Collection[Mapping[str, Any]]) -> list[str]:
    """The objects a goal's checks ask to move (each predicate's `moved`: targets and supports excluded), in
    first-mention order; a check of no registered predicate moves nothing (validation names it)."""
    out: list[str] = []
    for check in checks:
        pred = REGISTRY.get(str(check.get("check")))
        for name in pred.moved(check) if pred is not None else []:
            if name not in out:
                out.append(name)
    return out


def skill_words(kinds: Iterable[str]) -> list[SkillWords]:
    """The words of the predicates named in `kinds` (check names), by rank, each once; a name of no registered
    predicate, or of one without words, adds none."""
    words = {REGISTRY[k].naming for k in kinds if k in REGISTRY}
    return sorted((w for w in words if w is not None), key=lambda w: w.rank)


def fitting_examples(checks: Iterable[Mapping[str, Any]], several: bool) -> list[str]:
    """The planner's examples the checks' predicates say fit them, in the checks' order ("" where one says
    none): each predicate's `row_example` when the goal moves `several` objects and it has one, else its
    `example`. A check of no registered predicate (kept as written for validation to refuse) fits none."""
    out: list[str] = []
    for check in checks:
        pred = REGISTRY.get(str(check.get("check")))
        out.append("" if pred is None else (pred.row_example if several and pred.row_example else pred.example))
    return out


def register(cls: type[GoalPredicate]) -> type[GoalPredicate]:
    REGISTRY[cls.name] = cls()
    return cls


def _and(names: list[str]) -> str:
    """'a', 'a and b', 'a, b and c': names as a sentence lists them."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + f" and {names[-1]}"


def _xyz(values: list[float]) -> str:
    return ", ".join(f"{v:g}" for v in values)


def _tol() -> Arg:
    return tol_arg()


def _point(value: Any, dims: int) -> tuple[float, ...] | None:
    """`value` as a point of `dims` numbers, None when it is not one (a check as written may be malformed)."""
    if not isinstance(value, (list, tuple)) or len(value) != dims:
        return None
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return None
    return tuple(float(v) for v in value)


def named_point(check: Mapping[str, Any]) -> tuple[float, ...] | None:
    """The point a check writes out (its predicate's `named_point`); None for any other check, and for one of no
    registered predicate."""
    pred = REGISTRY.get(str(check.get("check")))
    return pred.named_point(check) if pred is not None else None


class _AtPoint(GoalPredicate):
    """A centre at a point the check writes out (`point_arg`: [x, y] or [x, y, z]). The point is read in one
    place, `named_point`, from which the fixed-point constraint and the words follow."""

    point_arg: ClassVar[str]
    moves = ("obj",)
    example = "place"
    phrasings = {"": ("put {obj} at {xyz:xyz}", "move {obj} so that its centre is at {xyz:xyz}", "move {obj} to {xy:xy}",
                      "put {obj} at {xy:xy}", "place {obj} at the spot {xy:xy}", "{obj} goes to {xy:xy}")}

    def named_point(self, a: Args) -> tuple[float, ...] | None:
        return _point(a.get(self.point_arg), 3 if self.point_arg == "xyz" else 2)

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        point = self.named_point(a)
        if point is None:  # a check that did not validate fixes nothing (validation names it)
            return []
        return [FixedPoint(source, a["obj"], point[0], point[1], point[2] if len(point) > 2 else None, a["tol"])]

    def words(self, a: Args) -> str:
        return f"put {a['obj']} at ({_xyz(a[self.point_arg])})"


@register
class At(_AtPoint):
    name, doc, point_arg = "at", "centre within tol of xyz", "xyz"
    naming = SkillWords("place", "set objects with their centres at target x, y, z positions", 6)
    args = (Arg("obj", "object"), Arg("xyz", "xyz"), _tol())
    measure = staticmethod(geo.at)


@register
class NearXY(_AtPoint):
    name, doc, point_arg = "near_xy", "centre within tol of xy, any height", "xy"
    naming = SkillWords("place", "set objects down at target x, y positions on the table", 7)
    args = (Arg("obj", "object"), Arg("xy", "xy"), _tol())
    measure = staticmethod(geo.near_xy)


@register
class OnTop(GoalPredicate):
    name, doc, moves = "on_top", "a rests on b (b may be a list: a rests across all)", ("a",)
    naming = SkillWords("stack", "set one object centred on top of another", 1)
    example = "stack"
    args = (Arg("a", "object"), Arg("b", "object_or_objects"), _tol())
    phrasings = {"": ("put {a} on {b}", "stack {a} on top of {b}", "place {a} onto {b}", "set {a} down on {b}"),
                 "b+": ("put {a} on {b}, resting across them", "lay {a} across {b}")}
    measure = staticmethod(geo.on_top)

    def extra_problems(self, a: Args) -> list[str]:
        if a["a"] in _names(a["b"]):
            return [f"check on_top: an object cannot rest on itself ({a['a']!r})"]
        return []

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [RestsOn(source, a["a"], tuple(_names(a["b"])), a["tol"])]

    def words(self, a: Args) -> str:
        return f"put {a['a']} on {_and(_names(a['b']))}"


@register
class InBox(GoalPredicate):
    name, doc, moves = "in_box", "obj lies inside the box", ("obj",)
    naming = SkillWords("put_in_box", "put objects into the open box, each at its own spot", 2)
    example = "box"
    args = (Arg("obj", "object"), _tol())
    phrasings = {"": ("put {obj} in the box", "drop {obj} into the box", "place {obj} inside the box",
                      "{obj} goes in the box")}
    measure = staticmethod(geo.in_box)

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [Inside(source, a["obj"], "box", a["tol"])]

    def words(self, a: Args) -> str:
        return f"put {a['obj']} in the box"


@register
class AlignedRow(GoalPredicate):
    name, doc, moves = "aligned", "a straight row along axis", ("objs",)
    naming = SkillWords("arrange", "arrange objects in a straight row", 3)
    row_example = "line"
    args = (Arg("objs", "objects", min_items=2), Arg("axis", "axis"), _tol())
    measure = staticmethod(geo.aligned)
    phrasings = {"": ("line up {objs} in a row along {axis:axis}", "put {objs} in a straight line along {axis:axis}")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [Aligned(source, tuple(a["objs"]), a["axis"], a["tol"])]

    def words(self, a: Args) -> str:
        return f"line up {_and(a['objs'])} in a row along {a['axis']}"


@register
class Spacing(GoalPredicate):
    name, doc, moves = "spacing", "neighbours in list order d apart", ("objs",)
    naming = SkillWords("arrange", "keep objects evenly spaced", 4)
    row_example = "line"
    args = (Arg("objs", "objects", min_items=2), Arg("d", "number", low=0, high=0.5), _tol(),
            Arg("axis", "axis", False, None))
    measure = staticmethod(geo.spacing)
    phrasings = {"": ("space {objs} {d:cm} apart along {axis:axis}, in that order",
                      "space {objs} {d:cm} apart, in that order",
                      "set {objs} one after another along {axis:axis}, neighbours {d:cm} apart",
                      "put {objs} so that each is {d:cm} from the next, in that order")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        objs = a["objs"]
        return [Offset(source, p, q, a["d"], a.get("axis"), a["tol"]) for p, q in zip(objs, objs[1:])]

    def words(self, a: Args) -> str:
        along = f" along {a['axis']}" if a.get("axis") else ""
        return f"space {_and(a['objs'])} {a['d'] * 100:g} cm apart{along}, in that order"


@register
class Order(GoalPredicate):
    name, doc, moves = "order", "coordinate on axis increases in list order", ("objs",)
    naming = SkillWords("arrange", "order objects along an axis", 5)
    row_example = "line"
    args = (Arg("objs", "objects", min_items=2), Arg("axis", "axis", axes=("x", "y", "z")),
            Arg("min_gap", "number", False, 0.01, 0, 0.5))
    measure = staticmethod(geo.order)
    phrasings = {"": ("order {objs} by increasing {axis}", "arrange {objs} in order of increasing {axis}",
                      "order {objs} by increasing {axis}, each at least {min_gap:cm} beyond the one before",
                      "arrange {objs} by increasing {axis}, neighbours at least {min_gap:cm} apart along it"),
                 "axis=y": ("arrange {objs} from right to left, in that order",
                            "arrange {objs} from right to left, each at least {min_gap:cm} further left than the last"),
                 "axis=z": ("order {objs} by height, the lowest first",
                            "order {objs} by height, each centre at least {min_gap:cm} above the one before")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        objs = a["objs"]
        return [Ordered(source, p, q, a["axis"], a["min_gap"]) for p, q in zip(objs, objs[1:])]

    def tightened(self, a: Args) -> dict[str, Any]:
        return {**a, "min_gap": float(a["min_gap"]) + PLAN_MARGIN / 2}

    def words(self, a: Args) -> str:
        return f"order {_and(a['objs'])} by increasing {a['axis']}"


@register
class Unchanged(GoalPredicate):
    name, doc, goal = "unchanged", "objs (or all but except) did not move", False
    args = (Arg("objs", "objects", False, None), Arg("except", "objects", False, None), _tol())
    measure = staticmethod(geo.unchanged)
    phrasings = {"": ("don't move {objs}", "leave {objs} alone", "everything but {except} stays where it is",
                      "move nothing except {except}"), "objs-": ("keep {objs} where it is", "{objs} stays put"),
                 "objs+": ("keep {objs} where they are",),  # "rest": when `except` is all that the goal moves
                 "rest": ("everything else stays", "don't move anything else", "keep the rest where it is")}

    def extra_problems(self, a: Args) -> list[str]:
        if not a.get("objs") and "except" not in a:
            return ["check unchanged: give 'objs' (objects that must not move) or 'except' "
                    "(every other object must not move)"]
        return []

    def involved(self, a: Args, obs: Obs) -> list[str]:
        return geo.unchanged_objs(a, obs)

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [Kept(source, tuple(geo.unchanged_objs(a, obs)), a["tol"])]

    def words(self, a: Args) -> str:
        if a.get("objs"):
            one = len(a["objs"]) == 1
            return f"{_and(a['objs'])} {'stays where it is' if one else 'stay where they are'}"
        return f"everything but {_and(a['except'])} stays" if a.get("except") else "nothing moves"


@register
class Lifted(GoalPredicate):
    name, doc, moves = "lifted", "centre rose by at least dz", ("obj",)
    naming = SkillWords("lift", "lift an object off the table", 9)
    example = "lift"
    args = (Arg("obj", "object"), Arg("dz", "number", low=0, high=0.5))
    measure = staticmethod(geo.lifted)
    phrasings = {"": ("lift {obj} by at least {dz:cm}", "raise {obj} at least {dz:cm}",
                      "{obj} should end up at least {dz:cm} higher than it starts")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [Raised(source, a["obj"], a["dz"])]

    def tightened(self, a: Args) -> dict[str, Any]:
        return {**a, "dz": float(a["dz"]) + PLAN_MARGIN / 2}

    def words(self, a: Args) -> str:
        return f"lift {a['obj']} by at least {a['dz'] * 100:g} cm"


@register
class HeightOf(GoalPredicate):
    name, doc, moves = "height_of", "centre height within tol of z", ("obj",)
    naming = SkillWords("lift", "hold an object at a target height", 8)
    example = "stack"
    args = (Arg("obj", "object"), Arg("z", "number", low=-0.001, high=0.6), _tol())
    measure = staticmethod(geo.height_of)
    phrasings = {"": ("hold {obj} with its centre {z:cm} above the table",
                      "{obj} should end with its centre {z:cm} above the table")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [AtHeight(source, a["obj"], a["z"], a["tol"])]

    def words(self, a: Args) -> str:
        return f"hold {a['obj']} with its centre {a['z'] * 100:g} cm above the table"


@register
class OnTableRest(GoalPredicate):
    name, doc, goal = "on_table", "resting on the table", False
    example = "place"
    args = (Arg("obj", "object"), _tol())
    measure = staticmethod(geo.on_table)
    phrasings = {"": ("{obj} rests on the table", "set {obj} down on the table", "{obj} should end up on the table")}

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        return [OnTable(source, a["obj"], a["tol"])]

    def words(self, a: Args) -> str:
        return f"{a['obj']} rests on the table"


@register
class Stack(GoalPredicate):
    name, doc, moves = "stack", "a tower, bottom first, on the table", ("objs",)
    naming = SkillWords("stack", "stack objects into a column, bottom first", 0)
    example = "stack"
    args = (Arg("objs", "objects", min_items=2), _tol())
    measure = staticmethod(geo.stack)
    phrasings = {"": ("stack {objs} into a tower, {objs[0]} at the bottom", "build a tower of {objs}, bottom first",
                      "pile {objs} into a tower with {objs[0]} at the bottom and {objs[-1]} on top")}

    def extra_problems(self, a: Args) -> list[str]:
        return ["check stack: needs at least 2 objects, bottom first"] if len(a["objs"]) < 2 else []

    def constraints(self, a: Args, obs: Obs, source: int) -> list[Constraint]:
        objs = a["objs"]
        return [OnTable(source, objs[0], a["tol"])] + [RestsOn(source, top, (base,), a["tol"])
                                                       for base, top in zip(objs, objs[1:])]

    def words(self, a: Args) -> str:
        return f"stack {_and(a['objs'])} into a tower, {a['objs'][0]} at the bottom"


# ------------------------------------------------------------------------------------ parse and evaluate

def normalize(check: Any, objects: Collection[str] | None = None) -> tuple[dict[str, Any], list[str]]:
    """Validate one check against the vocabulary (and the scene's object names when given).

    Returns the check with aliases resolved and defaults filled in, and a list of problems, each naming
    what is allowed. An empty problem list means the check can be evaluated.
    """
    if not isinstance(check, Mapping):
        return {}, [f"a check must be a JSON object like {{\"check\": \"near_xy\", ...}}, got {echo(check)}"]
    data = {ALIASES.get(k, k): v for k, v in check.items()}
    name = data.get("check")
    if name not in REGISTRY:
        return dict(data), [f"unknown check {echo(name)}; allowed: {', '.join(REGISTRY)}"]
    pred = REGISTRY[name]
    out: dict[str, Any] = {"check": name}
    problems: list[str] = []
    arg_names = [a.name for a in pred.args]
    for key in data:
        if key != "check" and key not in arg_names:
            problems.append(f"check {name}: unknown argument {echo(key)}; arguments are {', '.join(arg_names)}")
    movable = [o for o in objects if o != "box"] if objects is not None else None
    for arg in pred.args:
        if arg.name not in data or data[arg.name] is None:
            if arg.required:
                problems.append(f"check {name}: missing argument {arg.name!r} ({pred.signature()})")
            elif arg.default is not None:
                out[arg.name] = arg.default
            continue
        value, arg_problems = check_arg(name, arg, data[arg.name], movable)
        problems += arg_problems
        out[arg.name] = value
    if name == "unchanged" or not problems:  # `unchanged` says what it needs even beside other problems
        problems += pred.extra_problems(out)
    return out, problems


def evaluate(check: Mapping[str, Any], pre: Obs, post: Obs) -> CheckResult:
    """Evaluate one check on the pre/post observations; never raises (a bad check is a failed result)."""
    normalised, problems = normalize(check)
    name = str(normalised.get("check", "invalid"))
    if problems:
        return CheckResult(name, False, "invalid check: " + "; ".join(problems), {}, dict(check))
    return evaluate_normalised(REGISTRY[name], normalised, pre, post)


def evaluate_normalised(pred: GoalPredicate, normalised: Mapping[str, Any], pre: Obs, post: Obs) -> CheckResult:
    """`evaluate` for a check already normalised (a typed `rvlab.goals.check.Check`): no second parse."""
    name = pred.name
    try:
        return pred.evaluate(normalised, pre, post)
    except geo.CheckError as exc:
        return CheckResult(name, False, str(exc), {}, dict(normalised))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        return CheckResult(name, False, f"could not evaluate on this observation: {exc!r}", {}, dict(normalised))


__all__ += ["DEFAULT_TOL", "MAX_TOL", "PLAN_MARGIN"]
