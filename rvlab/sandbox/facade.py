"""The `robot` and `skills` objects skill code sees inside the worker.

`robot` forwards an allowlist of method names over the pipe; arguments are converted to plain data first
(anything else is refused here, before it reaches the parent), and the parent's answer comes back as plain
data or as a fresh exception carrying only a message. `skills` asks the parent for a stored skill's source
and hands it to the worker's executor, which compiles and runs it under the same policy and budget.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rvlab.sandbox.guards import (
    AttemptAborted,
    Budget,
    Facade,
    OutputSink,
    RobotAPIError,
    SimBudgetExceeded,
    SkillCallError,
)
from rvlab.sandbox.protocol import WorkerChannel, encode

MAX_PLAIN_ITEMS = 100_000
MAX_PLAIN_DEPTH = 32
MAX_CALL_BYTES = 1_000_000


class _PlainBudget:
    def __init__(self) -> None:
        self.items = 0


def to_plain(value: Any, what: str, depth: int = 0, budget: _PlainBudget | None = None) -> Any:
    """Convert to JSON-able plain data (tuples become lists) or raise TypeError saying what is allowed."""
    budget = budget or _PlainBudget()
    budget.items += 1
    if budget.items > MAX_PLAIN_ITEMS:
        raise TypeError(f"{what}: too much data (more than {MAX_PLAIN_ITEMS:,} values)")
    if depth > MAX_PLAIN_DEPTH:
        raise TypeError(f"{what}: data nested deeper than {MAX_PLAIN_DEPTH} levels")
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        if abs(value) > 10**300:
            raise TypeError(f"{what}: integer too large")
        return int(value)
    if isinstance(value, float):
        return float(value)  # NaN and inf travel as such; the parent's validation rejects them with a reason
    if isinstance(value, (list, tuple)):
        return [to_plain(v, what, depth + 1, budget) for v in value]
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise TypeError(f"{what}: dict keys must be strings, got {type(key).__name__}")
            out[key] = to_plain(item, what, depth + 1, budget)
        return out
    raise TypeError(f"{what}: only plain data can be passed (numbers, strings, lists, dicts, None); "
                    f"got {type(value).__name__}")


class WorkerLink:
    """Request/response over the worker channel. Requests carry ids and stale replies are skipped, so an
    error raised between sending and receiving (RecursionError, MemoryError) cannot desynchronise the pipe."""

    def __init__(self, channel: WorkerChannel, budget: Budget):
        self.channel = channel
        self.budget = budget
        self._next_id = 0
        self.calls = 0

    def request(self, message: dict[str, Any]) -> Any:
        self._next_id += 1
        rid = message["id"] = self._next_id
        try:
            data = encode(message)
        except (TypeError, ValueError) as exc:  # e.g. an int too long to print
            raise TypeError(f"robot.{message.get('m', 'call')}: arguments are not plain data ({exc})") from None
        if len(data) > MAX_CALL_BYTES:
            raise TypeError(f"robot.{message.get('m', 'call')}: arguments are too large ({len(data):,} bytes; "
                            f"the limit is {MAX_CALL_BYTES:,})")
        self.channel.send_bytes(data)
        while True:
            reply = self.channel.recv()
            if reply.get("t") == "re" and reply.get("id") == rid:
                break
        if reply.get("ok"):
            return reply.get("v")
        kind = reply.get("kind")
        text = str(reply.get("msg", "robot call failed"))
        if kind == "api":
            raise RobotAPIError(text)
        if kind == "budget":
            self.budget.fail(SimBudgetExceeded(text))
        if kind == "abort":
            self.budget.fail(AttemptAborted(text))
        raise RuntimeError(text)

    def notify(self, message: dict[str, Any]) -> None:
        self.channel.send(message)


class RobotFacade(Facade):
    _kind = "robot"


class SkillsFacade(Facade):
    _kind = "skills"


def make_robot(link: WorkerLink, methods: list[str], sink: OutputSink) -> RobotFacade:
    """One closure per allowed method; nothing else is reachable from the object."""

    def make(name: str) -> Callable[..., Any]:
        def method(*args: Any, **kwargs: Any) -> Any:
            link.budget.step()
            what = f"robot.{name}"
            if name == "log":
                if len(args) + len(kwargs) != 1:
                    raise TypeError("robot.log(msg) takes exactly one argument")
                text = str(args[0] if args else next(iter(kwargs.values())))
                kept = sink.take(text)
                if kept is None:
                    return None
                args, kwargs = (kept,), {}
            plain_args = to_plain(list(args), what)
            plain_kwargs = to_plain(dict(kwargs), what)
            message = {"t": "call", "m": name, "a": plain_args, "k": plain_kwargs}
            link.calls += 1
            return link.request(message)

        method.__name__ = name
        method.__qualname__ = f"robot.{name}"
        return method

    return RobotFacade({name: make(name) for name in methods})


def make_skills(link: WorkerLink, call_skill: Callable[[str, dict[str, Any]], Any]) -> SkillsFacade:
    names_cache: list[list[str]] = []

    def names() -> list[str]:
        if not names_cache:
            value = link.request({"t": "names"})
            names_cache.append([str(n) for n in value] if isinstance(value, list) else [])
        return list(names_cache[0])

    def list_() -> list[str]:
        link.budget.step()
        return names()

    def has(name: Any) -> bool:
        link.budget.step()
        return isinstance(name, str) and name in names()

    def call(*args: Any, **kwargs: Any) -> Any:
        link.budget.step()
        if len(args) != 1:
            raise SkillCallError("use skills.call(name, **kwargs): the skill name, then keyword arguments only")
        return call_skill(args[0], kwargs)

    list_.__name__ = "list"
    return SkillsFacade({"list": list_, "has": has, "call": call})
