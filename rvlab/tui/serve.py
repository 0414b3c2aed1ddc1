"""`rvlab serve`: the same lab in a web browser, through textual-serve (the Textual project's own server).

textual-serve starts one lab process per browser tab (`python -P -m rvlab` with Textual's web driver) and relays
its screen over a websocket to xterm.js in the page. The lab process reads its settings as any `rvlab` does;
flags given to `serve` (--llm, --scene, ...) reach it as RVLAB_* variables, the environment layer.

Two things textual-serve leaves to its caller: the child is started with `-P`, so the folder `serve` was
started from is not on its import path (a folder named `rvlab` there was imported instead of rvlab, and the
tab never got past its splash page); and a child that exits with an error has its last lines of stderr shown
in the page (`LabService`), where textual-serve only writes them to the server's terminal.
"""

from __future__ import annotations

import asyncio
import os
import shlex
import sys
from typing import Any

from rvlab.config import Settings
from rvlab.textsafe import terminal_text

STDERR_TAIL_BYTES = 8_000
"""How much of a failed lab's stderr the page shows: its traceback's end, where the error is."""


def lab_command() -> str:
    """The command each tab runs. `-P` (Python 3.11+): the working directory is not put on sys.path, so
    `-m rvlab` finds the installed rvlab, never a folder of that name where `rvlab serve` was started."""
    return shlex.join([sys.executable, "-P", "-m", "rvlab"])


def override_environment(overrides: dict[str, Any]) -> dict[str, str]:
    """Flags as the environment layer's variables (llm.backend -> RVLAB_LLM__BACKEND)."""
    return {"RVLAB_" + key.upper().replace(".", "__"): str(value) for key, value in overrides.items()
            if value is not None}


def failure_page(status: int | None, stderr: bytes) -> bytes:
    """What the browser's terminal shows when the lab process ended with an error: the status and the end of
    its stderr, control characters escaped (it is the child's text), lines ended for a terminal."""
    text = stderr[-STDERR_TAIL_BYTES:].decode("utf-8", "replace").strip() or "(nothing on stderr)"
    lines = [f"rvlab: the lab process exited with status {status} before it could draw:", "",
             *terminal_text(text).splitlines(), "", "Reload the page to try again."]
    return "\x1b[0m\x1b[2J\x1b[H".encode() + "\r\n".join(lines).encode("utf-8") + b"\r\n"


class _TeeReader:
    """The child's stderr as textual-serve reads it (`read(n)`), keeping the last bytes for the page."""

    def __init__(self, reader: asyncio.StreamReader) -> None:
        self.reader, self.tail = reader, b""

    async def read(self, n: int = -1) -> bytes:
        data = await self.reader.read(n)
        self.tail = (self.tail + data)[-STDERR_TAIL_BYTES:]
        return data


def lab_service_class() -> type:
    """textual-serve's AppService with a lab that fails shown in the page (imported late: textual-serve is an
    optional dependency, `pip install 'rvlab[web]'`)."""
    from textual_serve.app_service import AppService

    class LabService(AppService):
        """One tab's lab process; when it ends with an error, its status and stderr go to the page."""

        async def _open_app_process(self, width: int = 80, height: int = 24) -> Any:
            process = await super()._open_app_process(width, height)
            self._stderr_copy = process.stderr = _TeeReader(process.stderr)
            return process

        async def run(self) -> None:
            await super().run()
            process = self._process
            if process is None:
                return
            try:
                status = await asyncio.wait_for(process.wait(), 10)
            except asyncio.TimeoutError:
                return  # still running: not a failure to report
            if status != 0:
                try:
                    await self.remote_write_bytes(failure_page(status, self._stderr_copy.tail))
                except (ConnectionError, RuntimeError):
                    pass  # the tab is gone: nobody to show it to (the server's terminal has it)

    return LabService


def make_server(host: str, port: int) -> Any:
    """textual-serve's Server running `lab_command()`, each tab's process a `LabService`. textual-serve's
    Server takes the class from its module's `AppService` at each connection and has no parameter for it;
    `rvlab serve`'s process runs this one server, so the module's name is set to LabService for it."""
    from textual_serve import server as serve_module

    serve_module.AppService = lab_service_class()
    return serve_module.Server(lab_command(), host=host, port=port, title="rvlab")


def cmd_serve(args: Any, settings: Settings) -> int:
    try:
        import textual_serve.server  # noqa: F401
    except ImportError:
        print("rvlab: error: rvlab serve needs textual-serve: pip install 'rvlab[web]'", file=sys.stderr)
        return 2
    from rvlab.usage import settings_overrides
    from rvlab.preflight import PreflightError, check_run

    try:  # bad input is one line here, not a broken page per browser tab
        check_run(settings)
    except PreflightError as exc:
        print(terminal_text(f"rvlab: error: {exc}"), file=sys.stderr)
        return 2
    os.environ.update(override_environment(settings_overrides(args)))
    url = f"http://{args.host}:{args.port}"
    print(f"rvlab: serving the lab at {url} (one lab per browser tab; ctrl+c stops)", file=sys.stderr, flush=True)
    make_server(args.host, args.port).serve()
    return 0
