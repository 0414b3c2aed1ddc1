"""A status line for long headless work (`rvlab eval`, `rvlab bench library`): how many of how many, the time
so far and, once something has finished, an estimate of the time left.

Why not only lines: an evaluation printed a line when a run started or ended and nothing for minutes between,
and `bench library` ran 111 s with a line a phase; a person could not tell stuck from slow. On a terminal the
status line stays at the bottom of stderr and is redrawn in place (every second, and whenever a count
changes); the other lines are printed above it through `line()`, never through it. Elsewhere (a pipe, a log
file, a test) each change of the count is one plain line and nothing is redrawn, so logs stay readable.
Thread-safe: eval's runs report from several threads.
"""

from __future__ import annotations

import threading
import time
from typing import TextIO

from rvlab.textsafe import terminal_text

CLEAR = "\r\x1b[K"


def duration_text(seconds: float) -> str:
    """`42 s`, `3 min 10 s`, `1 h 5 min`: what a person reads at a glance."""
    s = int(round(max(0.0, seconds)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60} s" if s % 60 else f"{s // 60} min"
    return f"{s // 3600} h {(s % 3600) // 60} min"


def estimate_left(done: int, total: int, spent: float, parallel: int = 1) -> float | None:
    """Seconds left if the rest take as long as the finished ones did (`spent` is their summed time), `parallel`
    at a time; None before anything has finished."""
    if done <= 0 or total <= done:
        return None if done <= 0 else 0.0
    mean = spent / done
    waves = -(-(total - done) // max(1, parallel))  # ceiling: a partly filled last wave takes as long
    return mean * waves


class StatusLine:
    """`StatusLine(err, "eval", total=5, unit="run", parallel=2)`; `start_one()`, `finish_one(seconds)`,
    `step(text)` (a phase of work that counts one), `line(text)` for an ordinary line, `close()` at the end."""

    def __init__(self, out: TextIO, label: str, total: int, unit: str = "step", parallel: int = 1,
                 tty: bool | None = None, tick_s: float = 1.0, estimate: bool = True) -> None:
        """`estimate`: say the time left (for units of like length, as eval's runs; not for bench's phases)."""
        self.out, self.label, self.total, self.unit, self.parallel = out, label, total, unit, parallel
        self.estimate = estimate
        self.tty = bool(getattr(out, "isatty", lambda: False)()) if tty is None else tty
        self.done = self.running = 0
        self.spent = 0.0  # summed time of the finished units (the estimate's base)
        self.phase = ""
        self.started = time.monotonic()
        self._lock = threading.Lock()
        self._shown = ""
        self._closed = threading.Event()
        if self.tty:
            threading.Thread(target=self._tick, args=(tick_s,), name=f"{label}-status", daemon=True).start()

    # -- what happened -------------------------------------------------------------------------------------

    def start_one(self) -> None:
        with self._lock:
            self.running += 1
            self._draw()

    def finish_one(self, seconds: float) -> None:
        with self._lock:
            self.running = max(0, self.running - 1)
            self.done += 1
            self.spent += seconds
            self._draw(changed=True)

    def step(self, text: str) -> None:
        """The next phase of a sequence of `total` (bench): the phase before it counts as done."""
        with self._lock:
            now = time.monotonic()
            if self.phase:
                self.done += 1
            self.phase = text
            self.spent = now - self.started
            self._draw(changed=True)

    def line(self, text: str) -> None:
        """An ordinary line, printed above the status line (which is redrawn under it on a terminal)."""
        with self._lock:
            if self.tty and self._shown:
                self.out.write(CLEAR)
            self.out.write(terminal_text(text) + "\n")
            if self.tty and self._shown:
                self.out.write(self._shown)
            self.out.flush()

    def close(self) -> None:
        """Take the status line off the terminal (the caller prints its own summary)."""
        self._closed.set()
        with self._lock:
            if self.tty and self._shown:
                self.out.write(CLEAR)
                self.out.flush()
            self._shown = ""

    # -- drawing -------------------------------------------------------------------------------------------

    def text(self) -> str:
        elapsed = time.monotonic() - self.started
        parts = [f"{self.label}: {self.done} of {self.total} {self.unit}s done"]
        if self.running:
            parts[0] += f", {self.running} running"
        if self.phase:
            parts.append(self.phase)
        parts.append(duration_text(elapsed))
        left = estimate_left(self.done, self.total, self.spent, self.parallel)
        if self.estimate and left is not None and self.done < self.total:
            parts.append(f"about {duration_text(left)} left")
        return " · ".join(parts)

    def _draw(self, changed: bool = False) -> None:
        """Redraw in place on a terminal; elsewhere one line when the count or phase changed (under the lock)."""
        if self._closed.is_set():
            return
        text = self.text()
        if self.tty:
            self._shown = CLEAR + terminal_text(text)
            self.out.write(self._shown)
            self.out.flush()
        elif changed:
            self.out.write(terminal_text(text) + "\n")
            self.out.flush()

    def _tick(self, every_s: float) -> None:
        while not self._closed.wait(every_s):
            with self._lock:
                self._draw()
