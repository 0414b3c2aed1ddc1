"""`rvlab report` shows where the LLM time went, from the server figures each call left in `llm.jsonl`: seconds per
verified task, prompt evaluation vs generation, the cached share, per role, and what the token counts count.

The run is the hand-written fixture `gamma` (one verified task; curriculum 2 s, planner 4 s, critic 1 s) with
server timings added to its calls: the curriculum and planner as llama.cpp's OpenAI API reports them
(curriculum: 150 prompt tokens, none cached, 1.5 s + 0.5 s; planner: 300 prompt tokens, 250 cached, 0.25 s + 3.5 s),
the critic as Ollama's API does (no cached count, 0.4 s + 0.5 s).
"""

import json
import shutil
from pathlib import Path

from rvlab.runs.metrics import RunSet, run_metrics
from rvlab.runs.report import write_report

GAMMA = Path(__file__).parent / "fixtures" / "runs" / "set_b" / "run-1" / "runs" / "gamma"
TIMINGS = {
    "curriculum": {"api": "openai", "prompt_counted": "all", "prompt_tokens": 150, "prompt_cached": 0,
                   "prompt_evaluated": 150, "completion_tokens": 30, "prompt_eval_s": 1.5, "generation_s": 0.5},
    "planner": {"api": "openai", "prompt_counted": "all", "prompt_tokens": 300, "prompt_cached": 250,
                "prompt_evaluated": 50, "completion_tokens": 100, "prompt_eval_s": 0.25, "generation_s": 3.5},
    "critic": {"api": "ollama", "prompt_counted": "evaluated", "prompt_evaluated": 100, "completion_tokens": 20,
               "prompt_eval_s": 0.4, "generation_s": 0.5, "load_s": 0.1, "server_total_s": 1.0},
}


def timed_run(tmp_path: Path) -> Path:
    run = tmp_path / "gamma"
    shutil.copytree(GAMMA, run)
    records = [json.loads(line) for line in (run / "llm.jsonl").read_text().splitlines()]
    for r in records:
        r["extra"] = {"server_timing": TIMINGS[r["role"]]}
    (run / "llm.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return run


def test_llm_time_per_role_and_per_verified_task(tmp_path: Path) -> None:
    lt = run_metrics(timed_run(tmp_path)).to_dict()["llm_time"]
    assert lt["verified_tasks"] == 1 and lt["llm_s_per_verified_task"] == 7.0
    total = lt["total"]
    assert (total["prompt_eval_s"], total["generation_s"], total["split_calls"]) == (2.15, 4.5, 3)
    assert total["cached_share"] == round(250 / 450, 4) and total["cache_calls"] == 2  # Ollama's call cannot say
    assert lt["per_role"]["planner"]["cached_share"] == round(250 / 300, 4)
    assert lt["per_role"]["critic"]["cached_share"] is None and lt["per_role"]["critic"]["load_s"] == 0.1
    assert total["prompt_tokens_counted"] == {"all": 2, "evaluated": 1}


def test_report_markdown_and_json_show_the_llm_time(tmp_path: Path) -> None:
    files = write_report([RunSet.load([timed_run(tmp_path)], "G")], tmp_path / "out", plots=False)
    md = files.markdown.read_text()
    assert "## LLM time" in md and "7.0 LLM s per verified task (1 verified)." in md
    assert "| planner | 1 | 4.0 | 0.2 | 3.5 | 1/1 | 0.0 | 83.3% (1/1) | 300 | 50 (1/1) | 100 |" in md
    assert "| critic | 1 | 1.0 | 0.4 | 0.5 | 1/1 | 0.1 | - (0/1) | 100 | 100 (1/1) | 20 |" in md
    assert "| LLM s per verified task | 7.0 |" in md and "| cached share of prompt tokens | 55.6% |" in md
    assert "prompt tokens in 1 call(s): prompt tokens the server evaluated" in md
    assert "cached share = cached prompt tokens / all prompt tokens" in md  # the definitions say what it means
    aggregate = json.loads(files.json_path.read_text())["sets"][0]["aggregate"]
    assert aggregate["llm_s_per_verified_task"] == 7.0 and aggregate["prompt_eval_s"] == 2.15


def test_runs_recorded_before_timings_were_kept_say_so(tmp_path: Path) -> None:
    files = write_report([RunSet.load([GAMMA], "G")], tmp_path / "out", plots=False)
    md = files.markdown.read_text()
    assert "| prompt evaluation, total (s, server) | - |" in md
    assert "prompt tokens in 3 call(s): not reported" in md
