"""Regression: a recorded real session with qwen2.5-coder:1.5b (this CPU, ../shared/tools/real-llm.sh) replays to
the same decisions. The recording (tests/fixtures/replay/) was made with

    RVLAB_LOOP__CURRICULUM=ladder RVLAB_LOOP__REFLECTION=when_checks_fail RVLAB_LOOP__CRITIC=when_unchecked \
        RVLAB_LLM__OPENAI_BASE_URL=http://127.0.0.1:28080/v1 \
        rvlab --auto --llm openai --model qwen2.5-coder:1.5b --tasks 9 --record FILE

(the settings it was recorded with are in the expected summary's "env" and applied here)

so prompt building, parsing, validation, sandboxed execution, checks and the verdict policy are all re-run
for real against the recorded completions; only the model's thinking is replayed. A change to a prompt
template makes the replay diverge (with a message naming the request): re-record then.
"""

from ladder_replay import expected as ladder_expected
from ladder_replay import ladder_replay


def test_recorded_small_model_session_replays_to_the_same_outcome(tmp_path_factory):
    # the replay is made once per session: test_replay_suite starts its learned-library runs from its library
    expected = ladder_expected()
    replayed = ladder_replay(tmp_path_factory)
    assert replayed.code == 0, replayed.err[-3000:]
    summary = replayed.summary
    assert summary["backend"] == "replay"
    got = [(t["name"], t["success"], t["attempts"], t["checks_passed"]) for t in summary["tasks"]]
    want = [(t["name"], t["success"], t["attempts"], t["checks_passed"]) for t in expected["tasks"]]
    assert got == want
    assert summary["tokens_total"] == expected["tokens_total"]
    assert sum(t["success"] for t in summary["tasks"]) == sum(t["success"] for t in expected["tasks"]) > 0
