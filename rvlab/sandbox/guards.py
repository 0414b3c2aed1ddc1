"""Run-time half of the language policy: the guard functions RestrictedPython's rewritten code calls, the
trimmed builtins, the step budget and the output cap. Used inside the worker only.

Everything here returns either skill-owned values or objects whose every reachable attribute is plain data
or a worker-side closure; attribute names starting with `_` are never reachable, so closures, frames and
modules behind them stay hidden.
"""

from __future__ import annotations

import difflib
import math
import operator
import sys
import types
from collections.abc import Callable, Iterator
from typing import Any

from RestrictedPython.Guards import (
    full_write_guard,
    guarded_iter_unpack_sequence,
    guarded_unpack_sequence,
    safer_getattr,
)
from RestrictedPython.transformer import INSPECT_ATTRIBUTES

from rvlab.sandbox.policy import ALLOWED_IMPORTS, STEP_FUNC, STEP_HANDLER_FUNC, STEP_VALUE_FUNC

HANDLER_STEPS = 100
RECURSION_HANDLER_STEPS = 10_000


# --- errors skill code can see -----------------------------------------------------------------------------

class RobotAPIError(ValueError):
    """A robot call was rejected by the simulator-side validation (message says what is allowed)."""


class SkillCallError(Exception):
    """skills.call failed: unknown skill, bad keyword arguments, depth limit or a composition cycle."""


class AttemptAborted(BaseException):
    """Ends the attempt no matter what the skill catches. Not reachable by name from skill code
    (BaseException is not a builtin there), and re-raised at the top of every handler once set."""

    ending = "raised"


class StepBudgetExceeded(AttemptAborted):
    ending = "step_budget"


class SimBudgetExceeded(AttemptAborted):
    ending = "raised"


class OutputLimitExceeded(AttemptAborted):
    ending = "raised"


# --- the step budget ---------------------------------------------------------------------------------------

def innermost_skill_frame() -> tuple[str | None, int | None]:
    """(skill name, line) of the innermost frame running skill code, from the live stack."""
    frame = sys._getframe(1)
    while frame is not None:
        filename = frame.f_code.co_filename
        if filename.startswith("<skill:"):
            return filename[7:-1], frame.f_lineno
        frame = frame.f_back
    return None, None


class Budget:
    """Counts steps (loop iterations, function calls, handlers) and remembers a fatal abort.

    Once `abort` is set every later step raises a fresh copy, so code that swallows the error with a bare
    `except:` or `finally:` re-raises it on its next statement.
    """

    def __init__(self, limit: int, source_lines: Callable[[str], list[str]] | None = None):
        self.limit = limit
        self.steps = 0
        self.abort: AttemptAborted | None = None
        self.where: tuple[str | None, int | None] = (None, None)  # skill and line where the budget ran out
        self._source_lines = source_lines

    def _raise_again(self) -> None:
        exc = self.abort
        assert exc is not None
        raise type(exc)(*exc.args)

    def step(self) -> None:
        if self.abort is not None:
            self._raise_again()
        self.steps += 1
        if self.steps > self.limit:
            skill, line = self.where = innermost_skill_frame()
            code = ""
            if self._source_lines and skill is not None and line:
                lines = self._source_lines(skill)
                if 0 < line <= len(lines):
                    code = f" (`{lines[line - 1].strip()[:100]}`)"
            self.abort = StepBudgetExceeded(
                f"step budget of {self.limit:,} loop iterations/calls used up: probably an infinite loop or runaway recursion at line {line}{code}"
                f" in skill {skill!r}. Make every loop end (for i in range(n), or a condition that changes, "
                "with a limit on attempts) and do not catch this error.")
            self._raise_again()

    def step_handler(self) -> None:
        """Entering an except/finally block: an exception was raised, which costs far more than a step."""
        self.steps += HANDLER_STEPS - 1
        if isinstance(sys.exc_info()[1], RecursionError):
            # handling a RecursionError at the depth limit is very slow; `try: f() finally: f()` recursion
            # would otherwise run for minutes inside the budget
            self.steps += RECURSION_HANDLER_STEPS
        self.step()

    def step_value(self, value: Any) -> Any:
        self.step()
        return value

    def fail(self, exc: AttemptAborted) -> None:
        """Make `exc` sticky and raise it."""
        self.abort = exc
        self._raise_again()

    def counted(self, iterable: Any) -> Iterator[Any]:
        step = self.step
        for item in iter(iterable):
            step()
            yield item


# --- output (print and robot.log share one cap) ------------------------------------------------------------

class OutputSink:
    """Caps the characters an attempt may emit; everything past the cap is dropped with one notice."""

    def __init__(self, emit: Callable[[str], None], max_chars: int):
        self._emit = emit
        self.remaining = max_chars
        self.max_chars = max_chars
        self.truncated = False

    def take(self, text: str) -> str | None:
        """The part of `text` that still fits, or None when nothing does (the notice is sent once)."""
        if self.remaining <= 0:
            self._notice()
            return None
        if len(text) > self.remaining:
            text = text[: self.remaining]
            self.remaining = 0
            return text
        self.remaining -= len(text)
        return text

    def _notice(self) -> None:
        if not self.truncated:
            self.truncated = True
            self._emit(f"[output truncated: the limit of {self.max_chars:,} characters per attempt was reached]")

    def write_line(self, line: str) -> None:
        kept = self.take(line)
        if kept is not None:
            self._emit(kept)
            if self.remaining <= 0:
                self._notice()


class PrintCollector:
    """What RestrictedPython's rewritten `print(...)` calls: `_print_(_getattr_)._call_print(...)`."""

    def __init__(self, sink: OutputSink, getattr_: Callable[..., Any]):
        self._sink = sink
        self._getattr = getattr_
        self._partial = ""
        self.txt: list[str] = []

    def write(self, text: str) -> None:
        text = self._partial + str(text)
        *lines, self._partial = text.split("\n")
        for line in lines:
            self._sink.write_line(line)
        if len(self._partial) > 10_000:
            self._sink.write_line(self._partial)
            self._partial = ""

    def flush(self) -> None:
        if self._partial:
            self._sink.write_line(self._partial)
            self._partial = ""

    def _call_print(self, *objects: Any, sep: Any = " ", end: Any = "\n", file: Any = None, flush: bool = False) -> None:
        if file is not None:
            raise TypeError("print(file=...) is not available in skills; print() writes to the attempt log")
        sep = " " if sep is None else str(sep)
        end = "\n" if end is None else str(end)
        self.write(sep.join(str(o) for o in objects) + end)
        self.flush()

    def __call__(self) -> str:
        return ""


# --- attribute access -------------------------------------------------------------------------------------

_BLOCKED_ATTRS = frozenset(INSPECT_ATTRIBUTES) | {"mro", "obj", "format", "format_map", "f_trace_lines"}


class Facade:
    """Base of the worker-side proxies (`robot`, `skills`). Only names in `_members` are reachable."""

    _kind = "object"

    def __init__(self, members: dict[str, Callable[..., Any]]):
        object.__setattr__(self, "_members", dict(members))

    def __setattr__(self, name: str, value: Any) -> None:
        raise TypeError(f"{self._kind} cannot be modified")

    def __repr__(self) -> str:
        return f"<{self._kind}>"


def guarded_getattr(obj: Any, name: Any, default: Any = None, _raise: bool = True) -> Any:
    """`obj.name` for skill code: facades expose their allowlist; everything else via RestrictedPython's
    safer_getattr (no `_names`, no str.format, no frames). Failures raise a fresh AttributeError that holds
    no reference to `obj` (a host AttributeError's `.obj` would hand the object to the skill)."""
    if type(name) is not str:
        raise TypeError("attribute name must be a string")
    if isinstance(obj, Facade):
        members = object.__getattribute__(obj, "_members")
        if name in members:
            return members[name]
        if not _raise:
            return default
        allowed = ", ".join(sorted(members))
        raise AttributeError(f"{obj._kind} has no attribute {name!r}; available: {allowed}") from None
    if name in _BLOCKED_ATTRS or name.startswith("_"):
        if not _raise:
            return default
        raise AttributeError(f"attribute {name!r} is not available in skills") from None
    try:
        # An explicit sentinel: safer_getattr's own default (None) would make every missing attribute None,
        # so `obs.ee_position` or `[1, 2].lenght` would compute with None instead of raising.
        value = safer_getattr(obj, name, _MISSING)
    except AttributeError:
        value = _MISSING
    except NotImplementedError as exc:
        raise NotImplementedError(str(exc)) from None
    if value is not _MISSING:
        return value
    if not _raise:
        return default
    raise AttributeError(_missing_message(obj, name)) from None


_MISSING = object()


def _missing_message(obj: Any, name: str) -> str:
    """Python's message, plus the fix a skill author most likely needs: a dict key, or a close name."""
    if isinstance(obj, MathNamespace):
        text = f"module 'math' has no attribute {name!r}"
    else:
        text = f"{_type_name(obj)!r} object has no attribute {name!r}"
    try:
        if isinstance(obj, dict) and name in obj:
            return f"{text}; it is a key of this dict: write [{name!r}] (e.g. obs[{name!r}])"
        if isinstance(obj, dict):
            return f"{text}; this is a dict: read its entries with [key] (keys: {_some_keys(obj)})"
        public = [n for n in dir(obj) if not n.startswith("_")]
        close = difflib.get_close_matches(name, public, n=2)
        if close:
            return f"{text}; did you mean {' or '.join(repr(c) for c in close)}?"
        if name in ("length", "lenght", "size", "count") and hasattr(obj, "__len__"):
            return f"{text}; use len(...) for the number of items"
    except Exception:  # noqa: BLE001 - the plain message is still right
        pass
    return text


def _some_keys(obj: dict[Any, Any], limit: int = 8) -> str:
    keys = [repr(k) for k in list(obj)[:limit] if isinstance(k, str)]
    return ", ".join(keys) + (", ..." if len(obj) > limit else "") if keys else "none"


def _type_name(obj: Any) -> str:
    try:
        return type(obj).__name__
    except Exception:  # pragma: no cover - defensive
        return "object"


def skill_getattr(obj: Any, name: Any, *default: Any) -> Any:
    """The `getattr` builtin skills see."""
    if default:
        return guarded_getattr(obj, name, default[0], _raise=False)
    return guarded_getattr(obj, name)


def skill_hasattr(obj: Any, name: Any) -> bool:
    marker = object()
    return guarded_getattr(obj, name, marker, _raise=False) is not marker


def guarded_getitem(obj: Any, index: Any) -> Any:
    if isinstance(obj, Facade):
        raise TypeError(f"{obj._kind} cannot be indexed")
    return obj[index]


def guarded_write(obj: Any) -> Any:
    if isinstance(obj, Facade):
        raise TypeError(f"{obj._kind} cannot be modified")
    return full_write_guard(obj)


_INPLACE = {
    "+=": operator.iadd, "-=": operator.isub, "*=": operator.imul, "/=": operator.itruediv,
    "//=": operator.ifloordiv, "%=": operator.imod, "**=": operator.ipow, "<<=": operator.ilshift,
    ">>=": operator.irshift, "&=": operator.iand, "^=": operator.ixor, "|=": operator.ior,
    "@=": operator.imatmul,
}


def inplacevar(op: str, x: Any, y: Any) -> Any:
    func = _INPLACE.get(op)
    if func is None:
        raise SyntaxError(f"operator {op} is not allowed")
    return func(x, y)


def guarded_apply(func: Any, *args: Any, **kwargs: Any) -> Any:
    return func(*args, **kwargs)


class MathNamespace(types.SimpleNamespace):
    """The type of the `math` stand-in (named so an error can say "module 'math'")."""


def math_namespace() -> types.SimpleNamespace:
    """A fresh stand-in for `math` holding its public functions and constants: skills never get the host
    module object itself (and `from math import sqrt` works, because these are real attributes)."""
    return MathNamespace(**{k: v for k, v in vars(math).items() if not k.startswith("_")})


def make_import(modules: dict[str, Any]) -> Callable[..., Any]:
    def guarded_import(name: str, globals: Any = None, locals: Any = None, fromlist: Any = (), level: int = 0) -> Any:
        if level == 0 and name in modules:
            return modules[name]
        raise ImportError(f"import of {name!r} is not allowed in skills; only `import math` is available")

    return guarded_import


_PLAIN_BUILTINS = (
    "None", "False", "True", "Ellipsis", "abs", "all", "any", "bin", "bool", "callable", "chr", "complex",
    "dict", "divmod", "enumerate", "filter", "float", "frozenset", "hash", "hex", "int", "isinstance",
    "issubclass", "iter", "len", "list", "map", "max", "min", "next", "oct", "ord", "pow", "range", "repr",
    "reversed", "round", "set", "slice", "sorted", "str", "sum", "tuple", "zip", "id",
    "ArithmeticError", "AssertionError", "AttributeError", "Exception", "FloatingPointError", "ImportError",
    "IndexError", "KeyError", "LookupError", "MemoryError", "NameError", "NotImplementedError",
    "OverflowError", "RecursionError", "RuntimeError", "StopIteration", "TypeError", "UnboundLocalError",
    "ValueError", "ZeroDivisionError",
)


def make_builtins(budget: Budget, sink: OutputSink) -> dict[str, Any]:
    """A fresh builtins dict for one attempt (shared by the skills it composes)."""
    import builtins as host_builtins

    table: dict[str, Any] = {name: getattr(host_builtins, name) for name in _PLAIN_BUILTINS}
    table.update({
        "getattr": skill_getattr,
        "hasattr": skill_hasattr,
        "RobotAPIError": RobotAPIError,
        "SkillCallError": SkillCallError,
        "__import__": make_import({name: math_namespace() for name in ALLOWED_IMPORTS}),
        "_getattr_": guarded_getattr,
        "_getitem_": guarded_getitem,
        "_getiter_": budget.counted,
        "_iter_unpack_sequence_": guarded_iter_unpack_sequence,
        "_unpack_sequence_": guarded_unpack_sequence,
        "_write_": guarded_write,
        "_inplacevar_": inplacevar,
        "_apply_": guarded_apply,
        "_print_": lambda getattr_=None: PrintCollector(sink, guarded_getattr),
        STEP_FUNC: budget.step,
        STEP_VALUE_FUNC: budget.step_value,
        STEP_HANDLER_FUNC: budget.step_handler,
    })
    return table
