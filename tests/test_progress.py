"""The status line of long headless work (rvlab.progress): the count, the time so far, an estimate once a unit
has finished; redrawn in place on a terminal with ordinary lines above it, one plain line a change elsewhere."""

from __future__ import annotations

import io

from rvlab.progress import CLEAR, StatusLine, duration_text, estimate_left


def test_the_estimate_is_the_mean_of_the_finished_ones_times_the_waves_left():
    assert estimate_left(0, 5, 0.0) is None  # nothing finished: no basis for an estimate
    assert estimate_left(1, 3, 10.0) == 20.0
    assert estimate_left(2, 5, 20.0, parallel=2) == 20.0  # 3 left, 2 at a time: two more waves of 10 s
    assert estimate_left(5, 5, 50.0) == 0.0
    assert [duration_text(s) for s in (4.4, 60, 190, 3900)] == ["4 s", "1 min", "3 min 10 s", "1 h 5 min"]


def test_off_a_terminal_each_change_is_one_plain_line():
    out = io.StringIO()
    status = StatusLine(out, "eval", total=3, unit="run", tty=False)
    status.start_one()  # a run started: no line of its own (the caller says so)
    status.line("eval: run 1/3 started")
    status.finish_one(12.0)
    status.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "eval: run 1/3 started"
    assert lines[1].startswith("eval: 1 of 3 runs done · ") and lines[1].endswith("about 24 s left")
    assert "\r" not in out.getvalue() and "\x1b" not in out.getvalue()


def test_on_a_terminal_the_status_stays_under_the_other_lines():
    out = io.StringIO()
    status = StatusLine(out, "bench library", total=4, unit="phase", tty=True, tick_s=60, estimate=False)
    status.step("loading the embedding model")
    status.line("a line from the work")
    status.step("10 skills: reindex")
    status.close()
    text = out.getvalue()
    # the line is printed on a cleared row, then the status is drawn again below it
    assert f"{CLEAR}a line from the work\n{CLEAR}bench library: 0 of 4 phases done · loading the embedding model" in text
    assert "bench library: 1 of 4 phases done · 10 skills: reindex" in text
    assert text.endswith(CLEAR) and "left" not in text  # no estimate for phases of unlike length


def test_eval_progress_goes_through_the_status_line():
    from rvlab.runs.evaluate import Progress

    out = io.StringIO()
    say = Progress(out, StatusLine(out, "eval", total=2, unit="run", tty=False))
    say("[run 1] \x1b]0;PWNED\x07 line")  # a child's line: escaped, as before
    assert "\x1b" not in out.getvalue() and "[run 1]" in out.getvalue()
