"""The wire between parent and worker: one JSON object per line over a pair of pipes.

JSON, not pickle: the worker runs untrusted code, and unpickling anything it sends would hand it the parent.
Lines are bounded so a misbehaving worker cannot make the parent buffer without limit.
"""

from __future__ import annotations

import json
import os
import select
import time
from typing import Any

MAX_LINE_BYTES = 4 * 1024 * 1024


class ProtocolError(Exception):
    """The other side sent something that is not a well-formed message."""


def _host_default(value: Any) -> Any:
    """numpy scalars and arrays (or anything with the same methods) from the simulator side."""
    for attr in ("tolist", "item"):
        method = getattr(value, attr, None)
        if callable(method):
            return method()
    raise TypeError(f"{type(value).__name__} is not plain data")


def encode(message: dict[str, Any], host: bool = False) -> bytes:
    """One line of JSON. `host=True` (parent side) also converts numpy values the simulator may return."""
    # ensure_ascii keeps every newline escaped, so one message is always exactly one line
    text = json.dumps(message, separators=(",", ":"), ensure_ascii=True, default=_host_default if host else None)
    return text.encode("ascii") + b"\n"


def decode(line: bytes) -> dict[str, Any]:
    try:
        message = json.loads(line)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise ProtocolError(f"not JSON: {exc}") from None
    if not isinstance(message, dict) or not isinstance(message.get("t"), str):
        raise ProtocolError("a message must be an object with a string 't'")
    return message


class ParentChannel:
    """The parent's end: non-blocking, deadline-aware reads and writes, so the parent never hangs."""

    def __init__(self, read_fd: int, write_fd: int, max_line: int = MAX_LINE_BYTES):
        self.read_fd = read_fd
        self.write_fd = write_fd
        self.max_line = max_line
        self._buf = bytearray()
        self.eof = False
        os.set_blocking(read_fd, False)
        os.set_blocking(write_fd, False)

    def send(self, message: dict[str, Any], timeout: float = 5.0) -> None:
        data = memoryview(encode(message, host=True))
        deadline = time.monotonic() + timeout
        while data:
            try:
                n = os.write(self.write_fd, data)
                data = data[n:]
                continue
            except BlockingIOError:
                pass
            except (BrokenPipeError, OSError) as exc:
                raise EOFError(f"worker pipe closed: {exc}") from None
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError("worker is not reading its pipe")
            select.select([], [self.write_fd], [], remaining)

    def pop_line(self) -> dict[str, Any] | None:
        """A complete buffered message, if any (no system call)."""
        end = self._buf.find(b"\n")
        if end < 0:
            if len(self._buf) > self.max_line:
                raise ProtocolError(f"message longer than {self.max_line} bytes")
            return None
        line = bytes(self._buf[:end])
        del self._buf[: end + 1]
        return decode(line)

    def fill(self) -> bool:
        """Read what is available; False on end of file."""
        try:
            chunk = os.read(self.read_fd, 1 << 16)
        except BlockingIOError:
            return True
        except OSError:
            chunk = b""
        if not chunk:
            self.eof = True
            return False
        self._buf += chunk
        return True

    def recv(self, timeout: float) -> dict[str, Any] | None:
        """The next message, None if none arrived within `timeout`; EOFError when the worker is gone."""
        deadline = time.monotonic() + timeout
        while True:
            message = self.pop_line()
            if message is not None:
                return message
            if self.eof:
                raise EOFError("worker closed its pipe")
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            ready, _, _ = select.select([self.read_fd], [], [], remaining)
            if ready and not self.fill():
                message = self.pop_line()
                if message is not None:
                    return message
                raise EOFError("worker closed its pipe")

    def close(self) -> None:
        for fd in (self.read_fd, self.write_fd):
            try:
                os.close(fd)
            except OSError:
                pass


class WorkerChannel:
    """The worker's end: plain blocking reads and single writes (the worker has nothing else to do)."""

    def __init__(self, read_fd: int, write_fd: int):
        self._in = os.fdopen(read_fd, "rb", buffering=1 << 16)
        self._out = write_fd

    def send(self, message: dict[str, Any]) -> None:
        self.send_bytes(encode(message))

    def send_bytes(self, data: bytes) -> None:
        """Write one encoded line; a blocking pipe write of the whole buffer, so lines never interleave."""
        view = memoryview(data)
        while view:
            n = os.write(self._out, view)
            view = view[n:]

    def recv(self) -> dict[str, Any]:
        line = self._in.readline(MAX_LINE_BYTES + 1)
        if not line:
            raise EOFError("parent closed the pipe")
        return decode(line)
