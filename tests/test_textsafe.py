"""rvlab.textsafe.echo: an error message quotes what was given, never a screenful of it."""

from __future__ import annotations

from rvlab.textsafe import ECHO_LIMIT, echo


def test_short_values_are_quoted_as_repr():
    for value in (1, 0.05, "cube_red", None, [0.5, 0.1], 1e308):
        assert echo(value) == repr(value)


def test_long_values_are_cut_and_say_how_long_they_were():
    huge = 10 ** 308
    text = echo(huge)
    assert len(text) < ECHO_LIMIT + 30 and text.startswith("1000") and "(309 characters)" in text
    assert len(echo("x" * 1_000_000)) < ECHO_LIMIT + 30
