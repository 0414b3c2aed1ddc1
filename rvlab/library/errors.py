"""Errors the library raises, each carrying a message written for the person at the terminal.

The CLI prints `str(exc)` and exits 1, so every message names the path or skill involved and, where there
is one, the command that fixes it.
"""

from __future__ import annotations


class LibraryError(Exception):
    """Base class: something about the library prevents the operation; the message says what and where."""


class LibraryUnreadable(LibraryError):
    """The library directory cannot be read or created (permissions, not a directory, not a library)."""


class LibraryLocked(LibraryError):
    """Another process holds the embedded Qdrant index of this library (local mode allows one at a time)."""

    exit_status = 2
    """What every command refused for it exits with (`--auto`, `skills ...`): the README's 'in use' status."""


class IndexUnavailable(LibraryError):
    """The vector index cannot be opened or reached (corrupt local files, unreachable server)."""


class SkillNotFound(LibraryError, KeyError):
    """No such skill, or no such version of it."""

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0]) if self.args else "skill not found"


class InvalidSkill(LibraryError, ValueError):
    """A skill file is not a valid skill module (syntax, missing SKILL_METADATA or run, bad name)."""


class SidecarError(LibraryError, ValueError):
    """A sidecar (vN.json) is missing, not JSON, or does not have the expected fields."""


class SkillDamaged(LibraryError):
    """A stored version's code does not match the sha256 in its sidecar (truncated, emptied, edited in place):
    it is not served; `rvlab skills doctor` restores it from the run that produced it or an export."""
