"""The motion benchmark runs end to end with a handful of trials (figures come from `rvlab bench motion`)."""

import json
import subprocess
import sys

from rvlab.bench.motion import run_motion_bench


def test_bench_motion_reports_all_fields():
    result = run_motion_bench(trials=2, speed=1.0, seed=1)
    for key in ("trials", "pick_success_rate", "place_success_rate", "ee_error_mm", "place_error_mm",
                "tower_height_ok", "joint_limit_violations", "real_time_factor", "pick_place_sim_s",
                "pick_place_wall_s"):
        assert key in result
    assert result["trials"] == 2
    assert result["pick_success_rate"] == 1.0
    assert result["ee_error_mm"]["p95"] < 1.0
    assert result["place_error_mm"]["max"] < 5.0
    assert result["joint_limit_violations"] == 0
    assert result["tower_height_ok"] is True
    assert result["real_time_factor"] > 0


def test_bench_cli_json(tmp_path):
    out = subprocess.run([sys.executable, "-m", "rvlab", "--home", str(tmp_path), "bench", "motion", "--trials", "1",
                          "--json"], capture_output=True, text=True, check=True)
    data = json.loads(out.stdout.strip().splitlines()[-1])
    assert data["trials"] == 1
