"""`rvlab bench planner` runs end to end on a few draws and reports its figures (the real figures come from
`rvlab bench planner --draws 2000 --execute 100`)."""

import json
import subprocess
import sys

from rvlab.bench.planner import run_planner_bench


def test_bench_planner_reports_the_figures_and_executes_in_physics():
    result = run_planner_bench(draws=40, execute=2, seed=3)
    assert result["draws"] == 40
    assert result["solved"] + result["unsatisfiable"] + result["left_to_skill"] == 40
    assert result["silent_failures"] == 0 and result["unsound_unsatisfiable"] == 0
    assert result["solved_share_of_satisfiable"] >= 0.9
    assert result["executed"] == 2 and result["executed_passed"] == 2
    assert 0 < result["ms_per_goal_mean"] < 200


def test_bench_planner_cli_json_and_refuses_no_draws(tmp_path):
    out = subprocess.run([sys.executable, "-m", "rvlab", "--home", str(tmp_path), "bench", "planner", "--draws", "5",
                          "--execute", "0", "--json"], capture_output=True, text=True, check=True)
    data = json.loads(out.stdout.strip().splitlines()[-1])
    assert data["draws"] == 5 and "executed" not in data
    bad = subprocess.run([sys.executable, "-m", "rvlab", "--home", str(tmp_path), "bench", "planner", "--draws", "0"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "--draws" in bad.stderr
