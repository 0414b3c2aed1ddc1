"""rvlab: a terminal lab for autonomous robot skill learning."""

import sys as _sys

__version__ = "0.1.0"

# httpx (used by ollama, qdrant-client and our OpenAI backend) imports its optional CLI module, which loads
# `rich` whenever rich is installed. Only the TUI may load rich, so keep httpx's CLI out of the core.
_sys.modules.setdefault("httpx._main", None)  # type: ignore[arg-type]
