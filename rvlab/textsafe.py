"""Text every UTF-8 writer and every terminal accepts.

Python strings can hold lone surrogates (U+D800..U+DFFF) that UTF-8 cannot encode: a JSON `"\\ud800"` escape
from a model server, or a skill printing `chr(0xD800)`, yields one. Written to a UTF-8 file, stdout or a
terminal, such a string raises UnicodeEncodeError far from where it came in; these helpers turn each lone
surrogate into its visible `\\udXXX` escape at the boundary instead (the rest of the text is unchanged).

Text rvlab did not write (a skill's output and errors, a model's descriptions, a task file's text, a stored
SKILL_METADATA) is hostile on a terminal too: ESC starts sequences that clear the screen, set the window title
or forge hyperlinks, BEL rings, a C1 byte (U+009B) is a CSI on some terminals, and bidi overrides reorder what
is shown. `terminal_text` writes each of those as a visible escape; every print site of such text uses it
(prompts and files keep the text as it is: only the terminal is protected).
"""

from __future__ import annotations

import unicodedata

ESCAPE_ERRORS = "backslashreplace"
"""The codec error handler that writes what UTF-8 cannot hold as `\\udXXX` (a valid JSON escape too)."""

BIDI_CONTROLS = "\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069"
"""Characters that reorder how the text around them is displayed (the "Trojan source" characters)."""

LINE_BREAKS = "\n\t"
"""What `terminal_text` keeps by default: rvlab's own output is made of lines, and tabs are harmless."""


def escape_surrogates(text: str) -> str:
    """`text` unchanged if UTF-8 can encode it, else with every lone surrogate written as `\\udXXX`."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return text.encode("utf-8", ESCAPE_ERRORS).decode("utf-8")
    return text


def _visible(char: str) -> str:
    """The escape a person reads in place of one control character: `\\x1b`, `\\u202e`."""
    code = ord(char)
    return f"\\x{code:02x}" if code <= 0xFF else f"\\u{code:04x}"


def _escape_table(keep: str) -> dict[int, str]:
    """Every C0/C1 control, DEL and bidi control, minus `keep`, mapped to its visible escape."""
    chars = [chr(c) for c in range(0x100) if unicodedata.category(chr(c)) == "Cc"] + list(BIDI_CONTROLS)
    return {ord(c): _visible(c) for c in chars if c not in keep}


_TABLES = {LINE_BREAKS: _escape_table(LINE_BREAKS), "": _escape_table("")}


def terminal_text(text: object, keep: str = LINE_BREAKS) -> str:
    """`text` (any object, as `str()` shows it) safe to write to a terminal: control characters other than
    those in `keep` (default newline and tab; `keep=""` for one table cell or one line) and lone surrogates
    become visible escapes. Idempotent: what it returns contains nothing it would escape again."""
    table = _TABLES.get(keep)
    if table is None:
        table = _TABLES.setdefault(keep, _escape_table(keep))
    return escape_surrogates(str(text)).translate(table)


ECHO_LIMIT = 60
"""Characters of a person's value an error message quotes: enough to recognise it, never a screenful."""


def echo(value: object, limit: int = ECHO_LIMIT) -> str:
    """`repr(value)` for an error message that quotes what was given, cut to `limit` characters with how long
    it was (`100000000000000000...(309 characters)`), so a huge number or a long string costs one short line."""
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}...({len(text):,} characters)"


__all__ = ["BIDI_CONTROLS", "ECHO_LIMIT", "ESCAPE_ERRORS", "LINE_BREAKS", "echo", "escape_surrogates",
           "terminal_text"]
