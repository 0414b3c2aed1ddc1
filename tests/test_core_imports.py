"""The core never loads textual or rich: only rvlab.tui may."""

import subprocess
import sys

CORE = ["rvlab.config", "rvlab.cli", "rvlab.events", "rvlab.sim.world", "rvlab.sim.robot_api", "rvlab.sim.commands",
        "rvlab.bench.motion"]
OPTIONAL = ["rvlab.sandbox.runner", "rvlab.library.store", "rvlab.agents.planner", "rvlab.agents.curriculum",
            "rvlab.agents.critic", "rvlab.agents.llm", "rvlab.loop", "rvlab.headless", "rvlab.runs.report"]


def test_core_does_not_import_textual_or_rich():
    code = (
        "import importlib, importlib.util, sys\n"
        f"for m in {CORE!r}: importlib.import_module(m)\n"
        f"for m in {OPTIONAL!r}:\n"
        "    if importlib.util.find_spec(m) is not None: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('textual', 'rich'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
