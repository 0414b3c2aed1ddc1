"""The base of the predicate registry: `GoalPredicate` (what every predicate class owns), `REGISTRY`, `register`,
and the readings of a goal that ask each check's class (which objects move, which it keeps, where they rest,
its written point, its words and examples).

Why its own module: the registry's shape and its readings change when a new kind of fact moves onto the classes;
the placement predicates (rvlab.goals.predicates_placement) change when a predicate's meaning does. Callers
import every name from rvlab.goals.predicates, which re-exports this module; the predicate modules
(placement, relational, articulated) subclass `GoalPredicate` and `register` themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Collection, Iterable, Mapping, Sequence

from rvlab.goals.args import Arg, tol_arg
from rvlab.goals.constraints import Constraint

__all__ = ["ALIASES", "CheckResult", "GoalPredicate", "PLAN_MARGIN", "REGISTRY", "RestPlace", "SkillWords",
           "fitting_examples", "moved_objects", "named_point", "point_moved", "register", "rest_places",
           "skill_words"]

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


@dataclass(frozen=True)
class RestPlace:
    """Where a task's checks put an object to rest other than on the table: on other objects (`on`), in the box
    (`box`) or held up (`up`, a lift); `said` is the check that says so, as the curriculum's messages write it."""

    kind: str
    said: str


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
    vocabulary: ClassVar[str] = "basic"  # which prompt vocabulary lists it (goals.vocabulary.vocabulary_text)
    needs_box: ClassVar[bool] = False  # asks for the scene's box: offered, and allowed, only where it has one
    always_extra_problems: ClassVar[bool] = False  # `extra_problems` said even beside its arguments' problems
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

    def scene_problems(self, a: Mapping[str, Any], obs: Obs) -> list[str]:
        """Problems the check has in this start scene alone (a place its start cannot define), which validation
        without a scene cannot see; [] for most predicates (the solver judges the rest)."""
        return []

    def moved(self, a: Mapping[str, Any]) -> list[str]:
        return [n for arg in self.moves for n in _names(a.get(arg))]

    def keeps(self, a: Mapping[str, Any], name: str) -> bool:
        """Whether this check keeps the object `name` where it is, read from the check alone (no scene): so what
        a task moves is its checks' moved objects less the kept ones (goals.vocabulary.moving_objects)."""
        return False

    def rests(self, a: Mapping[str, Any]) -> list[tuple[str, RestPlace]]:
        """Each object this check puts to rest elsewhere than the table, with where (read by `rest_places`)."""
        return []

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

    def with_point_moved(self, a: Mapping[str, Any], dx: float, dy: float) -> dict[str, Any]:
        """The same check with the point it writes out moved by (dx, dy) on the table (its height kept): how a
        learned task is re-targeted onto another layout (rvlab.tasks.reverify). A check that writes no point is
        returned as it is: a relation follows its objects by itself."""
        return dict(a)

    def words(self, a: Mapping[str, Any]) -> str:
        """The check as a person says it (rvlab.goals.readback joins a goal's into one sentence)."""
        return f"{self.name}({', '.join(f'{k}={v}' for k, v in a.items() if k not in ('check', 'tol'))})"

    def qualifies(self, a: Mapping[str, Any]) -> tuple[str, str] | None:
        """(object, words) when this check only says where an object a goal moves comes to rest: the read-back
        adds the words to that goal ("... on the table") instead of a clause of its own. None for the rest."""
        return None

    def words_beside(self, a: Mapping[str, Any], moved: Sequence[str]) -> str:
        """The check's words beside a goal that moves `moved` (a guard of everything but those: "everything
        else stays"); its own words otherwise."""
        return self.words(a)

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


def register(cls: type[GoalPredicate]) -> type[GoalPredicate]:
    REGISTRY[cls.name] = cls()
    return cls


def _predicate(check: Mapping[str, Any]) -> GoalPredicate | None:
    """The registered predicate a check names; None for one of no registered predicate (validation names it)."""
    return REGISTRY.get(str(check.get("check")))


def moved_objects(checks: Collection[Mapping[str, Any]]) -> list[str]:
    """The objects a goal's checks ask to move (each predicate's `moved`: targets and supports excluded), in
    first-mention order; a check of no registered predicate moves nothing (validation names it)."""
    out: list[str] = []
    for check in checks:
        pred = _predicate(check)
        for name in pred.moved(check) if pred is not None else []:
            if name not in out:
                out.append(name)
    return out


def rest_places(checks: Iterable[Mapping[str, Any]]) -> dict[str, RestPlace]:
    """Each object some check puts to rest elsewhere than the table, with the first check that says so (each
    predicate's `rests`). The one reading of "where does it rest" that the repair (a boilerplate on_table
    dropped), the curriculum (targets and contradictions) and the decomposition share."""
    out: dict[str, RestPlace] = {}
    for check in checks:
        pred = _predicate(check)
        for name, place in pred.rests(check) if pred is not None else []:
            out.setdefault(name, place)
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
        pred = _predicate(check)
        out.append("" if pred is None else (pred.row_example if several and pred.row_example else pred.example))
    return out


def named_point(check: Mapping[str, Any]) -> tuple[float, ...] | None:
    """The point a check writes out (its predicate's `named_point`); None for any other check, and for one of no
    registered predicate."""
    pred = _predicate(check)
    return pred.named_point(check) if pred is not None else None


def point_moved(check: Mapping[str, Any], dx: float, dy: float) -> dict[str, Any]:
    """The check with the point it writes out moved by (dx, dy) (its predicate's `with_point_moved`); a check of
    no registered predicate is returned as it is."""
    pred = _predicate(check)
    return pred.with_point_moved(check, dx, dy) if pred is not None else dict(check)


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
