"""`rvlab serve`: the same lab in a web browser, through textual-serve (the Textual project's own server).

textual-serve starts one lab process per browser tab (`python -m rvlab` with Textual's web driver) and relays
its screen over a websocket to xterm.js in the page. The lab process reads its settings as any `rvlab` does;
flags given to `serve` (--llm, --scene, ...) reach it as RVLAB_* variables, the environment layer.
"""

from __future__ import annotations

import os
import shlex
import sys
from typing import Any

from rvlab.config import Settings



def lab_command() -> str:
    return shlex.join([sys.executable, "-m", "rvlab"])


def override_environment(overrides: dict[str, Any]) -> dict[str, str]:
    """Flags as the environment layer's variables (llm.backend -> RVLAB_LLM__BACKEND)."""
    return {"RVLAB_" + key.upper().replace(".", "__"): str(value) for key, value in overrides.items()
            if value is not None}


def cmd_serve(args: Any, settings: Settings) -> int:
    try:
        from textual_serve.server import Server
    except ImportError:
        print("rvlab: error: rvlab serve needs textual-serve: pip install 'rvlab[web]'", file=sys.stderr)
        return 2
    from rvlab.cli import settings_overrides
    from rvlab.preflight import PreflightError, check_run

    try:  # bad input is one line here, not a broken page per browser tab
        check_run(settings)
    except PreflightError as exc:
        print(f"rvlab: error: {exc}", file=sys.stderr)
        return 2
    os.environ.update(override_environment(settings_overrides(args)))
    url = f"http://{args.host}:{args.port}"
    print(f"rvlab: serving the lab at {url} (one lab per browser tab; ctrl+c stops)", file=sys.stderr, flush=True)
    Server(lab_command(), host=args.host, port=args.port, title="rvlab").serve()
    return 0
