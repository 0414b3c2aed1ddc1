"""The lab's verdict panel says when an attempt was direct reuse (loop.reuse = direct): the library skill's call ran,
no planner wrote it; a planned attempt's verdict says nothing of the kind."""

from __future__ import annotations

from rvlab.tui.widgets.verdict_panel import VerdictPanel

CHECK = {"name": "near_xy", "passed": True, "detail": "near_xy: cube_green 2 mm from [0.38, -0.27]"}


def test_a_direct_reuse_verdict_names_the_reused_skill_and_a_planned_one_does_not():
    reused = VerdictPanel.render_verdict({"success": True, "checks": [CHECK], "checks_passed": True,
                                          "reason": "all checks passed", "reused": "place_cube_at@1"}).plain
    assert "reused, not planned: place_cube_at@1" in reused
    planned = VerdictPanel.render_verdict({"success": True, "checks": [CHECK], "checks_passed": True,
                                           "reason": "all checks passed"}).plain
    assert "reused" not in planned
