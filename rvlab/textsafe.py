"""Text every UTF-8 writer accepts.

Python strings can hold lone surrogates (U+D800..U+DFFF) that UTF-8 cannot encode: a JSON `"\\ud800"` escape
from a model server, or a skill printing `chr(0xD800)`, yields one. Written to a UTF-8 file, stdout or a
terminal, such a string raises UnicodeEncodeError far from where it came in; these helpers turn each lone
surrogate into its visible `\\udXXX` escape at the boundary instead (the rest of the text is unchanged).
"""

from __future__ import annotations

ESCAPE_ERRORS = "backslashreplace"
"""The codec error handler that writes what UTF-8 cannot hold as `\\udXXX` (a valid JSON escape too)."""


def escape_surrogates(text: str) -> str:
    """`text` unchanged if UTF-8 can encode it, else with every lone surrogate written as `\\udXXX`."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return text.encode("utf-8", ESCAPE_ERRORS).decode("utf-8")
    return text


__all__ = ["ESCAPE_ERRORS", "escape_surrogates"]
