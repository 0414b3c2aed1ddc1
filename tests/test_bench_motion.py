"""The motion benchmark runs end to end with a handful of trials (figures come from `rvlab bench motion`)."""

import json
import subprocess
import sys

from rvlab.bench.motion import run_fixture_bench, run_motion_bench


def test_bench_motion_reports_all_fields():
    result = run_motion_bench(trials=2, speed=1.0, seed=1, fixture_trials=0)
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


def test_bench_motion_reports_the_drawer_the_lid_and_the_push():
    result = run_fixture_bench(trials=2, speed=1.0, seed=0)
    assert result["fixture_trials"] == 2
    for key in ("drawer_open", "drawer_close", "lid_open", "lid_close"):
        assert result[key]["success_rate"] == 1.0, (key, result[key])
        assert result[key]["sim_s"] > 0
    assert result["drawer_open"]["open_fraction"]["p50"] > 0.8
    assert result["drawer_close"]["open_fraction"]["max"] < 0.05
    push = result["push"]
    assert push["trials"] == 2 and push["success_rate"] == 1.0 and push["error_mm"]["max"] < 15.0
