"""The attempt lifecycle in the parent: snapshot, run in a worker, serve its robot calls, kill, restore.

The simulation never leaves this process. The worker sends robot calls as plain data; each is passed to
`RobotAPI.call`, which validates it, and the plain answer (or just an error message) goes back. Whatever
the worker does, `run()` returns within the wall-clock limit: when the limit expires, or `stop()` is called
from any thread, the worker's process group is killed and the world is restored to the pre-attempt
snapshot (as on every ending other than `returned`).
"""

from __future__ import annotations

import json
import os
import select
import threading
import time
from collections.abc import Callable
from typing import Any

from rvlab.config import SandboxSettings
from rvlab.sandbox.policy import MAX_SOURCE_CHARS, skill_name_of
from rvlab.sandbox.process import READY_TIMEOUT_S, ExitInfo, WorkerLimits, WorkerPool, WorkerProcess
from rvlab.sandbox.protocol import ProtocolError
from rvlab.sandbox.result import ENDINGS, ErrorInfo, ExecutionResult, returned_ok
from rvlab.sandbox.sources import EmptySkillSource, SkillSource
from rvlab.textsafe import escape_surrogates

LogHook = Callable[[str], None]
FrameHook = Callable[[dict], None]

MOTION_METHODS = frozenset({"move_ee", "move_ee_linear", "open_gripper", "close_gripper", "wait"})
RECURSION_FRAMES = 200  # skill-level recursion allowed inside the worker
MAX_ERROR_TEXT = 4000


def default_wall_timeout(settings: SandboxSettings) -> float:
    """A little above the simulated budget: at real-time pacing (the lab) wall time tracks sim time."""
    if settings.wall_timeout_s and settings.wall_timeout_s > 0:
        return float(settings.wall_timeout_s)
    return settings.sim_budget_s * 1.25 + 5.0


def _class_names(exc: BaseException) -> set[str]:
    return {cls.__name__ for cls in type(exc).__mro__}


def _default_api_factory(world: Any) -> Any:
    from rvlab.sim.robot_api import RobotAPI

    return RobotAPI(world)


class _Attempt:
    """State of the attempt being served (logs in order, calls made, the last robot call)."""

    def __init__(self, api: Any, max_chars: int, on_log: LogHook | None, on_frame: FrameHook | None):
        self.api = api
        self.logs: list[str] = []
        self.log_chars = 0
        self.max_chars = max_chars
        self.truncated = False
        self.on_log = on_log
        self.on_frame = on_frame
        self.calls = 0
        self.last_call: str | None = None
        self._api_seen = len(getattr(api, "logs", []) or [])

    def add_log(self, line: str) -> None:
        # a skill may print any string; what UTF-8 cannot hold is escaped here, once, for every consumer
        line = escape_surrogates(line)
        if self.log_chars >= self.max_chars:
            if not self.truncated:
                self.truncated = True
                self._emit(f"[output truncated: more than {self.max_chars:,} characters]")
            return
        line = line[: self.max_chars - self.log_chars]
        self.log_chars += len(line)
        self._emit(line)

    def _emit(self, line: str) -> None:
        self.logs.append(line)
        if self.on_log is not None:
            try:
                self.on_log(line)
            except Exception:  # noqa: BLE001 - a display hook must not end the attempt
                pass

    def collect_api_logs(self) -> None:
        logs = getattr(self.api, "logs", None)
        if not logs or len(logs) <= self._api_seen:
            return
        new = logs[self._api_seen:]
        self._api_seen = len(logs)
        for line in new:
            self.add_log(str(line))

    def frame(self, world: Any) -> None:
        if self.on_frame is None:
            return
        try:
            self.on_frame(world.observation())
        except Exception:  # noqa: BLE001
            pass


class SandboxRunner:
    """Runs skill source in a fresh sandbox worker against `world` (see docs/ARCHITECTURE.md).

    `skills` is what `skills.call` can reach. `robot_api_factory(world)` builds the validated API for each
    attempt (default `rvlab.sim.robot_api.RobotAPI`). `on_log(line)` and `on_frame(observation)` are called
    in this thread as the attempt progresses (a frame after every motion call).
    """

    def __init__(
        self,
        world: Any,
        settings: SandboxSettings | None = None,
        skills: SkillSource | None = None,
        *,
        robot_api_factory: Callable[[Any], Any] | None = None,
        on_log: LogHook | None = None,
        on_frame: FrameHook | None = None,
        warm: bool = True,
    ):
        self.world = world
        self.settings = settings or SandboxSettings()
        self.skills: SkillSource = skills if skills is not None else EmptySkillSource()
        self.robot_api_factory = robot_api_factory or _default_api_factory
        self.on_log = on_log
        self.on_frame = on_frame
        self.limits = WorkerLimits(memory_mb=self.settings.memory_limit_mb, cpu_s=self.settings.cpu_limit_s)
        self.pool = WorkerPool(self.limits, warm=warm)
        self._run_lock = threading.Lock()
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._closed = False
        self.last_api: Any = None
        self.last_worker_pid: int | None = None
        # timing of the last attempt, for the benchmark
        self.timings: dict[str, float] = {}

    # --- public API --------------------------------------------------------------------------------------

    def use_world(self, world: Any) -> None:
        """Run the next attempts against `world` (a given task's own world); not while an attempt runs."""
        with self._run_lock:
            self.world = world

    def stop(self) -> None:
        """Kill the current attempt (safe from any thread); the world is restored and run() returns."""
        self._stop.set()
        try:
            os.write(self._wake_w, b"x")
        except (BlockingIOError, OSError):
            pass

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.pool.close()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> SandboxRunner:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    def run(
        self,
        source: str,
        kwargs: dict[str, Any] | None = None,
        skill_name: str | None = None,
        *,
        timeout_s: float | None = None,
        on_log: LogHook | None = None,
        on_frame: FrameHook | None = None,
    ) -> ExecutionResult:
        """Run `source`'s `run(robot, **kwargs)` once; always returns a result, never hangs."""
        kwargs = dict(kwargs or {})
        json.dumps(kwargs, allow_nan=True)  # TypeError/ValueError for the caller: kwargs must be plain data
        if not all(isinstance(k, str) for k in kwargs):
            raise TypeError("skill keyword argument names must be strings")
        name = skill_name or skill_name_of(source if isinstance(source, str) else "")
        with self._run_lock:
            if self._closed:
                raise RuntimeError("SandboxRunner is closed")
            return self._run(source, kwargs, name, timeout_s, on_log or self.on_log, on_frame or self.on_frame)

    # --- one attempt -------------------------------------------------------------------------------------

    def _new_api(self) -> Any:
        api = self.robot_api_factory(self.world)
        budget = float(self.settings.sim_budget_s)
        if callable(getattr(api, "begin_attempt", None)):
            api.begin_attempt(budget)
        elif callable(getattr(api, "reset_budget", None)):
            api.reset_budget(budget)
        else:
            try:
                api.sim_budget_s = budget
            except AttributeError:
                pass
        self.last_api = api
        return api

    def _drain_wakeups(self) -> None:
        self._stop.clear()
        try:
            while os.read(self._wake_r, 4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def _run(self, source: str, kwargs: dict[str, Any], name: str, timeout_s: float | None,
             on_log: LogHook | None, on_frame: FrameHook | None) -> ExecutionResult:
        t0 = time.perf_counter()
        self._drain_wakeups()
        wall_limit = float(timeout_s) if timeout_s and timeout_s > 0 else default_wall_timeout(self.settings)
        self.timings["deadline"] = t0 + wall_limit  # until the worker is ready (_serve restarts it from there)
        api = self._new_api()
        snapshot = self.world.snapshot()
        pre = self._observe()
        attempt = _Attempt(api, max(1000, 2 * self.settings.max_output_chars), on_log, on_frame)
        worker: WorkerProcess | None = None
        ended, returned, error = "worker_crash", None, None
        try:
            if not isinstance(source, str) or len(source) > MAX_SOURCE_CHARS:
                size = len(source) if isinstance(source, str) else 0
                ended, error = "compile_error", ErrorInfo(
                    "PolicyError", f"skill source must be text of at most {MAX_SOURCE_CHARS:,} characters "
                    f"(got {size:,})", None, name)
            else:
                try:
                    worker = self.pool.take()
                except OSError as exc:
                    error = ErrorInfo("WorkerCrash", f"could not start the sandbox worker: {exc}", None, name)
                else:
                    self.last_worker_pid = worker.pid
                    try:
                        ended, returned, error = self._serve(worker, source, kwargs, name, wall_limit, attempt)
                    except Exception as exc:  # noqa: BLE001 - a sandbox bug must still give a result
                        ended, returned = "worker_crash", None
                        error = ErrorInfo("WorkerCrash", f"internal sandbox error: {type(exc).__name__}: {exc}",
                                          None, name)
        finally:
            t_end = time.perf_counter()
            if worker is not None:
                worker.kill()
            self.timings["killed"] = time.perf_counter()
            attempt.collect_api_logs()
            post = self._observe()
            sim_time = float(getattr(api, "sim_time_s", 0.0) or 0.0)  # before a restore rewinds the clock
            restored = False
            if ended != "returned":
                self.world.restore(snapshot)
                restored = True
            discard = getattr(self.world, "discard", None)
            if callable(discard):
                discard(snapshot)  # pybullet keeps saved states in memory until removed
            self.timings["restored"] = time.perf_counter()
            self.timings["served_until"] = t_end
        if ended not in ENDINGS:  # pragma: no cover - defensive
            ended = "worker_crash"
        ok = ended == "returned" and returned_ok(returned)
        return ExecutionResult(
            ok=ok, returned=returned, error=error, logs=attempt.logs, pre=pre, post=post,
            sim_time_s=sim_time,
            wall_time_s=time.perf_counter() - t0, ended=ended, skill=name, calls=attempt.calls,
            restored=restored,
        )

    def _observe(self) -> dict | None:
        try:
            return self.world.observation()
        except Exception:  # noqa: BLE001 - an observation failure must not lose the result
            return None

    def _serve(self, worker: WorkerProcess, source: str, kwargs: dict[str, Any], name: str, wall_limit: float,
               attempt: _Attempt) -> tuple[str, Any, ErrorInfo | None]:
        """Drive the worker until it reports `done`, dies, runs out of time or is stopped.

        The wall limit is the skill's: it starts once the worker is ready. Why: a worker spawned on a loaded
        machine can take longer to start than a short limit (`exec --timeout 0.5`), and a limit that counted
        the start-up reported a skill that never ran as a crashed worker; the start-up has its own allowance
        (READY_TIMEOUT_S)."""
        methods = list(getattr(attempt.api, "METHODS", ()))
        channel = worker.channel
        t_ready = time.perf_counter()
        if not worker.wait_ready(READY_TIMEOUT_S):
            return self._crashed(worker, "the sandbox worker did not start")
        self.timings["ready"] = time.perf_counter() - t_ready
        deadline = self.timings["deadline"] = time.perf_counter() + wall_limit
        try:
            channel.send({
                "t": "run", "source": source, "name": name, "kwargs": kwargs, "methods": methods,
                "step_budget": int(self.settings.step_budget), "max_output": int(self.settings.max_output_chars),
                "max_depth": int(self.settings.max_call_depth), "recursion": RECURSION_FRAMES,
            })
        except (EOFError, TimeoutError):
            return self._crashed(worker, "the sandbox worker closed its pipe")
        self.timings["started"] = time.perf_counter()
        self.pool.replenish()
        allowed = set(methods)
        while True:
            if self._stop.is_set():
                return "stopped", None, ErrorInfo("Stopped", "the attempt was stopped by request; the world was "
                                                  "restored", None, name)
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                return "wall_timeout", None, self._timeout_error(wall_limit, attempt, name)
            try:
                message = channel.pop_line()
                if message is None:
                    ready, _, _ = select.select([channel.read_fd, self._wake_r], [], [], remaining)
                    if channel.read_fd in ready:
                        channel.fill()
                    message = channel.pop_line()
                    if message is None:
                        if channel.eof:
                            return self._crashed(worker)
                        continue
            except ProtocolError as exc:
                return self._crashed(worker, f"the sandbox worker broke the protocol ({exc})")
            kind = message["t"]
            try:
                if kind == "call":
                    reply = self._robot_call(message, allowed, attempt)
                    try:
                        channel.send(reply)
                    except (TypeError, ValueError):  # the simulator returned something that is not plain data
                        channel.send({"t": "re", "id": message.get("id"), "ok": False, "kind": "host",
                                      "msg": f"robot.{message.get('m')} returned data that is not plain data"})
                elif kind == "out":
                    attempt.add_log(str(message.get("text", "")))
                elif kind == "names":
                    channel.send({"t": "re", "id": message.get("id"), "ok": True, "v": self._skill_names()})
                elif kind == "src":
                    channel.send({"t": "re", "id": message.get("id"), "ok": True,
                                  "v": self._skill_source(message.get("name"))})
                elif kind == "done":
                    return self._finished(message, name)
                else:
                    return self._crashed(worker, f"the sandbox worker sent an unknown message {kind!r}")
            except (EOFError, TimeoutError):
                return self._crashed(worker)

    def _robot_call(self, message: dict[str, Any], allowed: set[str], attempt: _Attempt) -> dict[str, Any]:
        rid = message.get("id")
        method, args, kwargs = message.get("m"), message.get("a"), message.get("k")
        if not isinstance(method, str) or method not in allowed:
            return {"t": "re", "id": rid, "ok": False, "kind": "api",
                    "msg": f"robot has no method {method!r}; available: {', '.join(sorted(allowed))}"}
        if not isinstance(args, list) or not isinstance(kwargs, dict):
            return {"t": "re", "id": rid, "ok": False, "kind": "api", "msg": "malformed robot call"}
        attempt.calls += 1
        attempt.last_call = method
        try:
            value = attempt.api.call(method, args, kwargs)
            reply = {"t": "re", "id": rid, "ok": True, "v": value}
        except Exception as exc:  # noqa: BLE001 - only a message crosses back, never the exception
            names = _class_names(exc)
            text = str(exc)[:MAX_ERROR_TEXT]
            if "SimBudgetExceeded" in names:
                reply = {"t": "re", "id": rid, "ok": False, "kind": "budget",
                         "msg": f"robot.{method}: {text or 'the simulated-time budget of this attempt is used up'}"}
            elif "RobotAPIError" in names or isinstance(exc, (ValueError, TypeError)):
                reply = {"t": "re", "id": rid, "ok": False, "kind": "api", "msg": f"robot.{method}: {text}"}
            else:
                reply = {"t": "re", "id": rid, "ok": False, "kind": "host",
                         "msg": f"robot.{method} failed inside the simulator: {type(exc).__name__}: {text}"}
        attempt.collect_api_logs()
        if method in MOTION_METHODS:
            attempt.frame(self.world)
        return reply

    def _skill_names(self) -> list[str]:
        try:
            return [str(n) for n in self.skills.names()]
        except Exception:  # noqa: BLE001
            return []

    def _skill_source(self, name: Any) -> str | None:
        if not isinstance(name, str):
            return None
        try:
            text = self.skills.source(name)
        except Exception:  # noqa: BLE001
            return None
        return text if isinstance(text, str) and len(text) <= MAX_SOURCE_CHARS else None

    def _finished(self, message: dict[str, Any], name: str) -> tuple[str, Any, ErrorInfo | None]:
        ended = message.get("ended")
        if ended not in ENDINGS:
            return "worker_crash", None, ErrorInfo("WorkerCrash", f"the worker reported an unknown ending {ended!r}",
                                                   None, name)
        raw = message.get("error")
        error = None
        if isinstance(raw, dict):
            line = raw.get("line")
            skill = raw.get("skill")
            error = ErrorInfo(
                type=escape_surrogates(str(raw.get("type", "Error"))[:100]),
                message=escape_surrogates(str(raw.get("message", ""))[:MAX_ERROR_TEXT]),
                line=line if isinstance(line, int) and not isinstance(line, bool) else None,
                skill=escape_surrogates(str(skill)[:200]) if skill is not None else None,
            )
        elif ended != "returned":
            error = ErrorInfo("Error", "the attempt failed without details", None, name)
        return ended, message.get("returned") if ended == "returned" else None, error

    def _timeout_error(self, wall_limit: float, attempt: _Attempt, name: str) -> ErrorInfo:
        last = f"; the last robot call was robot.{attempt.last_call}" if attempt.last_call else ""
        return ErrorInfo("WallTimeout", f"the attempt ran past its wall-clock limit of {wall_limit:g} s and was "
                         f"killed{last}. Make loops end and keep robot waits short.", None, name)

    def _crashed(self, worker: WorkerProcess, why: str | None = None) -> tuple[str, Any, ErrorInfo | None]:
        info: ExitInfo = worker.reap(timeout=0.5)
        if info.returncode is None:
            info = worker.kill()
        sig = info.signal_name
        if sig == "SIGXCPU" or (sig == "SIGKILL" and info.cpu_s >= self.limits.cpu_s - 0.05):
            return "cpu_limit", None, ErrorInfo(
                "CPULimit", f"the attempt used its CPU limit of {self.limits.cpu_s} s in one long computation "
                "(for example a huge power, sum or string); make the computation smaller", None, None)
        detail = why or "the sandbox worker died"
        status = f"signal {sig}" if sig else f"exit status {info.returncode}"
        return "worker_crash", None, ErrorInfo("WorkerCrash", f"{detail} ({status})", None, None)
