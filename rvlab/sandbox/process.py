"""Worker processes from the parent's side: spawn, hand out warm, kill, and say how one died.

Workers are started with `subprocess` (fork+exec via vfork/posix_spawn: the child never runs a copy of the
parent's pybullet state), in a new session so `killpg` takes the whole group, with a minimal environment and
`-I` (isolated mode: no user site, no PYTHON* variables, no current directory on sys.path).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

from rvlab.sandbox.protocol import ParentChannel

READY_TIMEOUT_S = 20.0


@dataclass(frozen=True)
class WorkerLimits:
    memory_mb: int = 512
    cpu_s: int = 30
    nofile: int = 16


@dataclass(frozen=True)
class ExitInfo:
    """How a worker process ended: `returncode` as subprocess reports it, CPU seconds it used."""

    returncode: int | None
    cpu_s: float

    @property
    def signal_name(self) -> str | None:
        if self.returncode is None or self.returncode >= 0:
            return None
        try:
            return signal.Signals(-self.returncode).name
        except ValueError:
            return f"signal {-self.returncode}"


class WorkerProcess:
    """One spawned worker and its channel."""

    def __init__(self, limits: WorkerLimits):
        self.limits = limits
        self.spawned_at = time.perf_counter()
        cmd = [sys.executable, "-I", "-m", "rvlab.sandbox.worker", "--memory-mb", str(limits.memory_mb),
               "--cpu-s", str(limits.cpu_s), "--nofile", str(limits.nofile)]
        env = {"PATH": os.defpath, "LC_ALL": "C.UTF-8", "PYTHONDONTWRITEBYTECODE": "1"}
        stderr = None if os.environ.get("RVLAB_SANDBOX_DEBUG") else subprocess.DEVNULL
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=stderr,
                                     env=env, cwd="/", start_new_session=True, close_fds=True, bufsize=0)
        assert self.proc.stdin is not None and self.proc.stdout is not None
        # keep the file objects alive (they own the fds); the channel does raw, non-blocking I/O on them
        self.channel = ParentChannel(self.proc.stdout.fileno(), self.proc.stdin.fileno())
        self.ready = False
        self.exit: ExitInfo | None = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.exit is None and self.proc.poll() is None

    def wait_ready(self, timeout: float = READY_TIMEOUT_S) -> bool:
        """Consume the worker's `ready` line; False if it died or took too long."""
        if self.ready:
            return True
        try:
            message = self.channel.recv(timeout)
        except (EOFError, Exception):  # noqa: BLE001 - any failure means this worker is unusable
            return False
        self.ready = message is not None and message.get("t") == "ready"
        return self.ready

    def kill(self) -> ExitInfo:
        """SIGKILL the worker's process group and reap it (idempotent)."""
        if self.exit is not None:
            return self.exit
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        return self.reap()

    def reap(self, timeout: float | None = None) -> ExitInfo:
        """Wait for the process and record its exit status and CPU time."""
        if self.exit is not None:
            return self.exit
        cpu = 0.0
        code: int | None = None
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            try:
                pid, status, usage = os.wait4(self.proc.pid, 0 if deadline is None else os.WNOHANG)
            except ChildProcessError:
                code = self.proc.returncode
                break
            if pid:
                code = os.waitstatus_to_exitcode(status)
                cpu = usage.ru_utime + usage.ru_stime
                self.proc.returncode = code
                break
            if deadline is not None and time.monotonic() > deadline:
                return ExitInfo(None, 0.0)
            time.sleep(0.005)
        self.exit = ExitInfo(code, cpu)
        self._close()
        return self.exit

    def _close(self) -> None:
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                if stream is not None:
                    stream.close()
            except OSError:
                pass


class WorkerPool:
    """Keeps one worker warm so an attempt starts without paying the interpreter start-up.

    Every attempt gets a fresh process (`take()`); the runner calls `replenish()` once the attempt has
    started, so the replacement boots while the skill runs instead of delaying it.
    """

    def __init__(self, limits: WorkerLimits, warm: bool = True):
        self.limits = limits
        self.warm = warm
        self._lock = threading.Lock()
        self._spare: WorkerProcess | None = None
        self.spawned = 0
        if warm:
            self._spare = self._spawn()

    def _spawn(self) -> WorkerProcess:
        self.spawned += 1
        return WorkerProcess(self.limits)

    def take(self) -> WorkerProcess:
        with self._lock:
            worker, self._spare = self._spare, None
            if worker is not None and not worker.alive():
                worker.kill()
                worker = None
            if worker is None:
                worker = self._spawn()
            return worker

    def replenish(self) -> None:
        with self._lock:
            if self.warm and self._spare is None:
                try:
                    self._spare = self._spawn()
                except OSError:  # out of processes or memory: the next take() tries again
                    self._spare = None

    def close(self) -> None:
        with self._lock:
            if self._spare is not None:
                self._spare.kill()
                self._spare = None
