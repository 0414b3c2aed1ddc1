"""The sandbox worker: a short-lived child process that runs one attempt's skill code.

Started as `python -I -m rvlab.sandbox.worker --memory-mb M --cpu-s C` (spawned, never forked from the
parent that holds pybullet), in its own session so the parent can kill its whole process group. It imports
only the standard library, RestrictedPython and the small sandbox modules, then sets its rlimits, says
`ready`, waits for one `run` message, runs it and reports `done`. One worker serves one attempt: nothing a
skill does can outlive its attempt.

Protocol (JSON lines; fd 0 from the parent, the original fd 1 to the parent, fd 1 itself is /dev/null):
  worker -> parent  {"t": "ready"} | {"t": "call", "id", "m", "a", "k"} | {"t": "names", "id"}
                    | {"t": "src", "id", "name"} | {"t": "out", "text"} | {"t": "done", "ended", "returned", "error"}
  parent -> worker  {"t": "run", "source", "name", "kwargs", "methods", "step_budget", "max_output",
                     "max_depth", "recursion"} | {"t": "re", "id", "ok", "v" | "kind", "msg"}
"""

from __future__ import annotations

import os
import resource
import sys
from types import CodeType, TracebackType
from typing import Any

from rvlab.sandbox import guards
from rvlab.sandbox.facade import WorkerLink, make_robot, make_skills, to_plain
from rvlab.sandbox.guards import AttemptAborted, Budget, OutputSink, SkillCallError, StepBudgetExceeded, math_namespace
from rvlab.sandbox.policy import PolicyError, SkillSignature, check_call_kwargs, compile_skill, skill_signature
from rvlab.sandbox.protocol import WorkerChannel

MAX_MESSAGE_CHARS = 4000
MAX_RETURNED_CHARS = 100_000


def set_limits(memory_mb: int, cpu_s: int, nofile: int = 16) -> None:
    """Resource limits for this process, set after all imports so they do not slow or break start-up."""
    def limit(which: int, soft: int, hard: int | None = None) -> None:
        hard = soft if hard is None else hard
        try:
            current_hard = resource.getrlimit(which)[1]
            if current_hard != resource.RLIM_INFINITY:
                hard = min(hard, current_hard)
                soft = min(soft, hard)
            resource.setrlimit(which, (soft, hard))
        except (ValueError, OSError):
            pass

    if memory_mb > 0:
        limit(resource.RLIMIT_AS, memory_mb * 1024 * 1024)
    if cpu_s > 0:
        # soft limit -> SIGXCPU (terminates), hard limit -> SIGKILL one second later
        limit(resource.RLIMIT_CPU, cpu_s, cpu_s + 1)
    limit(resource.RLIMIT_FSIZE, 0)
    limit(resource.RLIMIT_CORE, 0)
    limit(resource.RLIMIT_NOFILE, nofile)
    if hasattr(resource, "RLIMIT_NPROC"):
        limit(resource.RLIMIT_NPROC, 0)


def _skill_frame(tb: TracebackType | None) -> tuple[str | None, int | None]:
    """(skill, line) of the innermost skill frame in a traceback."""
    found: tuple[str | None, int | None] = (None, None)
    while tb is not None:
        filename = tb.tb_frame.f_code.co_filename
        if filename.startswith("<skill:"):
            found = (filename[7:-1], tb.tb_lineno)
        tb = tb.tb_next
    return found


def _unrepresentable(reason: str) -> str:
    return (f"run() returned a value that cannot be sent back ({_clip(reason, 200)}); return True when the task "
            "succeeded and False when it did not (or small plain data: numbers, strings, lists, dicts)")


def _clip(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    return text if len(text) <= limit else text[:limit] + f"... [{len(text) - limit} more characters]"


class Execution:
    """One attempt inside the worker: the top-level skill plus everything it composes via skills.call."""

    def __init__(self, channel: WorkerChannel, run: dict[str, Any]):
        self.channel = channel
        self.name = str(run.get("name") or "skill")
        self.max_depth = int(run.get("max_depth", 8))
        self.recursion = int(run.get("recursion", 200))
        self.sources: dict[str, str] = {self.name: str(run.get("source", ""))}
        self.code: dict[str, CodeType] = {}
        self.signatures: dict[str, SkillSignature] = {}
        self.stack: list[str] = []
        self.budget = Budget(int(run.get("step_budget", 5_000_000)), self._lines)
        self.sink = OutputSink(lambda text: self.channel.send({"t": "out", "text": text}),
                               int(run.get("max_output", 20_000)))
        self.link = WorkerLink(channel, self.budget)
        methods = [str(m) for m in run.get("methods", []) if isinstance(m, str) and not m.startswith("_")]
        self.robot = make_robot(self.link, methods, self.sink)
        self.skills = make_skills(self.link, self.call_skill)
        self.builtins = guards.make_builtins(self.budget, self.sink)

    def _lines(self, skill: str) -> list[str]:
        return self.sources.get(skill, "").splitlines()

    # --- loading and calling skills ----------------------------------------------------------------------

    def _compile(self, name: str) -> CodeType:
        if name not in self.code:
            self.code[name] = compile_skill(self.sources[name], name)
        return self.code[name]

    def _signature(self, name: str) -> SkillSignature:
        if name not in self.signatures:
            self.signatures[name] = skill_signature(self.sources[name])
        return self.signatures[name]

    def _load_run(self, name: str) -> Any:
        """Execute the module body in fresh globals (no state is shared between calls) and return run."""
        # `math` is pre-bound (a fresh copy, never the host module): skills may use it, and small models
        # often forget the import; `import math` still works.
        namespace: dict[str, Any] = {"__builtins__": self.builtins, "__name__": f"skill_{name}",
                                     "skills": self.skills, "math": math_namespace()}
        exec(self._compile(name), namespace)
        run = namespace.get("run")
        if not callable(run) or getattr(run, "__code__", None) is None:
            raise SkillCallError(f"skill {name!r} defines no `def run(robot, **kwargs)`")
        return run

    def _invoke(self, name: str, kwargs: dict[str, Any]) -> Any:
        try:
            signature = self._signature(name)
        except ValueError as exc:
            raise SkillCallError(f"skill {name!r}: {exc}") from None
        problem = check_call_kwargs(name, signature, kwargs)
        if problem:
            raise SkillCallError(problem)
        run = self._load_run(name)
        self.stack.append(name)
        try:
            return run(self.robot, **kwargs)
        finally:
            self.stack.pop()

    def call_skill(self, name: Any, kwargs: dict[str, Any]) -> Any:
        """skills.call: same worker, same budget and limits; depth limit and cycle detection."""
        if not isinstance(name, str) or not name:
            raise SkillCallError("skills.call needs a skill name (a string) as its first argument")
        if name in self.stack:
            chain = " -> ".join(self.stack + [name])
            raise SkillCallError(f"composition cycle: {chain}; a skill must not call itself, directly or "
                                 "through other skills")
        if len(self.stack) >= self.max_depth:
            chain = " -> ".join(self.stack + [name])
            raise SkillCallError(f"skills.call nested deeper than {self.max_depth} levels: {chain}")
        if name not in self.sources:
            source = self.link.request({"t": "src", "name": name})
            if not isinstance(source, str):
                known = ", ".join(self.skills._members["list"]()) or "none"
                raise SkillCallError(f"no stored skill named {name!r}; stored skills: {known}")
            self.sources[name] = source
        try:
            self._compile(name)
        except PolicyError as exc:
            raise SkillCallError(f"stored skill {name!r} does not compile under the sandbox policy: {exc}") from None
        return self._invoke(name, kwargs)

    # --- the attempt -------------------------------------------------------------------------------------

    def run(self, kwargs: dict[str, Any]) -> dict[str, Any]:
        try:
            self._compile(self.name)
        except PolicyError as exc:
            return self._done("compile_error", None, "PolicyError", str(exc), exc.line, self.name)
        depth = 0
        frame = sys._getframe()
        while frame is not None:
            depth, frame = depth + 1, frame.f_back
        old_limit = sys.getrecursionlimit()
        sys.setrecursionlimit(depth + 40 + 4 * self.max_depth + self.recursion)
        try:
            returned = self._invoke(self.name, kwargs)
            if self.budget.abort is not None:
                raise self.budget.abort
        except BaseException as exc:  # noqa: BLE001 - every ending must be reported
            sys.setrecursionlimit(old_limit)
            return self._failure(exc)
        sys.setrecursionlimit(old_limit)
        plain, problem = self._result(returned)
        if problem is not None:
            return self._done("raised", None, "ResultError", problem, None, self.name)
        return {"t": "done", "ended": "returned", "returned": plain, "error": None}

    def _result(self, returned: Any) -> tuple[Any, str | None]:
        """(what goes back as `returned`, None), or (None, why it cannot be sent back).

        Plain data goes back as is (clipped to text when long); other objects as their clipped repr. A value
        too big or too deep to show at all (an int of thousands of digits, lists nested thousands deep) is an
        error for the skill author, never a crash of this worker: everything that can fail here is caught.
        """
        try:
            plain = to_plain(returned, "run()'s return value")
        except (TypeError, ValueError, RecursionError, MemoryError) as exc:
            reason = str(exc) if isinstance(exc, TypeError) else type(exc).__name__
            if "only plain data" not in reason:  # too large, too much, too deep: nothing sensible to show
                return None, _unrepresentable(reason)
            try:
                return _clip(repr(returned), 500), None
            except Exception as exc2:  # noqa: BLE001 - repr of a huge int: ValueError; of deep nesting: RecursionError
                return None, _unrepresentable(f"{type(exc2).__name__}: {exc2}")
        try:
            text = repr(plain)
        except Exception as exc:  # noqa: BLE001
            return None, _unrepresentable(f"{type(exc).__name__}: {exc}")
        if len(text) > MAX_RETURNED_CHARS:
            return _clip(text, 500), None
        return plain, None

    def _failure(self, exc: BaseException) -> dict[str, Any]:
        skill, line = _skill_frame(exc.__traceback__)
        abort = self.budget.abort
        if isinstance(exc, AttemptAborted) or abort is not None:
            chosen = abort if abort is not None else exc
            ending = getattr(chosen, "ending", "raised")
            if isinstance(chosen, StepBudgetExceeded):
                skill, line = self.budget.where if self.budget.where[1] else (skill, line)
            return self._done(ending, None, type(chosen).__name__, str(chosen), line, skill)
        if isinstance(exc, MemoryError):
            return self._done("memory_limit", None, "MemoryError",
                              f"the memory limit of this attempt was exceeded at line {line}; build smaller data "
                              "(no huge strings or lists)", line, skill)
        if isinstance(exc, RecursionError):
            return self._done("raised", None, "RecursionError",
                              f"recursion deeper than about {self.recursion} calls at line {line}; make the "
                              "recursion end, or use a loop", line, skill)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):  # cannot come from skill code; be explicit anyway
            return self._done("worker_crash", None, type(exc).__name__, "the worker was interrupted", line, skill)
        try:
            message = str(exc)
        except Exception:  # noqa: BLE001
            message = "<unprintable error>"
        if line is not None and skill in self.sources:
            lines = self._lines(skill)
            if 0 < line <= len(lines):
                message = f"{message} [line {line}: {lines[line - 1].strip()[:120]}]"
        return self._done("raised", None, type(exc).__name__, message, line, skill)

    def _done(self, ended: str, returned: Any, etype: str, message: str, line: int | None,
              skill: str | None) -> dict[str, Any]:
        error = {"type": etype, "message": _clip(message), "line": line, "skill": skill}
        return {"t": "done", "ended": ended, "returned": returned, "error": error}


def serve(channel: WorkerChannel) -> None:
    channel.send({"t": "ready", "pid": os.getpid()})
    message = channel.recv()
    if message.get("t") != "run":
        channel.send({"t": "done", "ended": "worker_crash", "returned": None,
                      "error": {"type": "ProtocolError", "message": "expected a run message", "line": None,
                                "skill": None}})
        return
    execution = Execution(channel, message)
    kwargs = message.get("kwargs") or {}
    if not isinstance(kwargs, dict):
        kwargs = {}
    try:
        done = execution.run(kwargs)
    except MemoryError:
        done = {"t": "done", "ended": "memory_limit", "returned": None,
                "error": {"type": "MemoryError", "message": "the memory limit of this attempt was exceeded",
                          "line": None, "skill": execution.name}}
    except Exception as exc:  # noqa: BLE001 - a bug here must still end as a reported attempt, not a dead worker
        done = {"t": "done", "ended": "worker_crash", "returned": None,
                "error": {"type": "WorkerCrash", "message": _clip(f"internal sandbox error: {type(exc).__name__}", 200),
                          "line": None, "skill": execution.name}}
    try:
        channel.send(done)
    except (TypeError, ValueError):  # not encodable after all: say so rather than die
        channel.send({"t": "done", "ended": "raised", "returned": None,
                      "error": {"type": "ResultError", "message": _unrepresentable("not JSON data"),
                                "line": None, "skill": execution.name}})


def parse_args(argv: list[str]) -> dict[str, int]:
    """`--memory-mb M --cpu-s C --nofile N` (no argparse: it costs start-up time)."""
    options = {"--memory-mb": 512, "--cpu-s": 30, "--nofile": 16}
    for flag, value in zip(argv[::2], argv[1::2]):
        if flag in options:
            options[flag] = int(value)
    return {key.lstrip("-").replace("-", "_"): value for key, value in options.items()}


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    out_fd = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # stray writes to stdout must never corrupt the protocol
    os.close(devnull)
    channel = WorkerChannel(0, out_fd)
    set_limits(args["memory_mb"], args["cpu_s"], args["nofile"])
    try:
        serve(channel)
    except (EOFError, BrokenPipeError):
        pass
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # skip interpreter teardown: nothing to clean up, and it is faster
