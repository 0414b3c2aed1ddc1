"""The run directory takes any string, and a failure to record never ends the loop.

Hostile strings: lone surrogates (a model's JSON escapes, a skill's chr(0xD800)), NUL, terminal escapes, the
characters `str.splitlines` treats as line ends (U+2028, U+0085, ...), a BOM, RTL override, emoji, combining
marks, quotes and backslashes. Unit tests on the recorder, then a real headless run and its resume with the
real Ollama client against the fake server, whose planner code prints them all and whose task description
holds them."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from fake_ollama import FakeOllama, Reply
from inprocess import completed

from rvlab import events as ev
from rvlab.loop.recorder import RunRecorder, read_jsonl

HOSTILE = ["\ud800", "\udfff", "x\udc80y", "\ud83e\udd16", "\x00", "\x1b[2J\x1b]0;pwned\x07", "\u2028", "\u2029",
           "\x85", "\x1c\x1d\x1e", "\x0b\x0c", "\r", "\r\n", "line1\nline2", "\ufeff", "\U0001F916", "e\u0301",
           "\u202e", "\\", '"', "\\ud800", "\t", "\x7f", "\uffff", "}\n{", "z" * 20_000]
JOINED = "|".join(HOSTILE)


def test_every_hostile_string_is_recorded_and_reads_back_unchanged(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path, "run")
    for text in HOSTILE:
        rec(ev.Notice(0, 0, "info", text))
        rec(ev.LogLine(0, 1, text))
    rec.llm.write({"prompt": JOINED, "completion": JOINED, "extra": {JOINED: HOSTILE}})
    rec.write_attempt_file(0, 1, "code.py", f"print({JOINED!r})\n# {JOINED}\n")
    rec.write_attempt_file(0, 1, "result.json", {"logs": HOSTILE, "pre": {"note": JOINED}, "post": {"x": 1}})
    rec.write_summary({"tasks": [{"failure": JOINED}]})
    rec.close()
    assert rec.problems == []

    # lossless as far as JSON goes: exactly what json.loads(json.dumps(text)) gives (a pair of lone
    # surrogates, \ud83e\udd16, reads back as the one character the pair spells)
    same = [json.loads(json.dumps(text)) for text in HOSTILE]
    events = read_jsonl(rec.dir / "events.jsonl")
    assert [e["text"] for e in events if e["kind"] == "notice"] == same
    assert [e["text"] for e in events if e["kind"] == "log_line"] == same
    raw = (rec.dir / "events.jsonl").read_bytes()
    assert raw.count(b"\n") == len(events) == 2 * len(HOSTILE)  # one record a line, whatever the text
    (llm,) = read_jsonl(rec.dir / "llm.jsonl")
    joined = json.loads(json.dumps(JOINED))
    assert llm["prompt"] == joined and llm["extra"] == {joined: same}
    attempt = rec.dir / "attempts" / "000-1"
    assert json.loads((attempt / "result.json").read_text(encoding="utf-8"))["logs"] == same
    assert json.loads((rec.dir / "summary.json").read_text(encoding="utf-8"))["tasks"][0]["failure"] == joined
    logs = (attempt / "logs.txt").read_text(encoding="utf-8")  # valid UTF-8: surrogates written as escapes
    assert "\\ud800" in logs and "\U0001F916" in logs and "\u2028" in logs
    code = (attempt / "code.py").read_text(encoding="utf-8")
    assert "\\udfff" in code


def test_a_failure_to_record_is_reported_once_and_never_raises(tmp_path: Path) -> None:
    heard: list[str] = []
    rec = RunRecorder(tmp_path, "run", on_problem=heard.append)
    nested: list = []
    for _ in range(5000):
        nested = [nested]
    cycle: list = []
    cycle.append(cycle)

    class Unprintable:
        def __str__(self) -> str:
            raise RuntimeError("no")

    # values JSON cannot express are recorded as notes, not errors
    rec(ev.ExecutionFinished(0, 1, {"returned": 10**5000, "deep": nested, "cycle": cycle, "odd": Unprintable(),
                                    (1, 2): "tuple key"}))
    rec.write_attempt_file(0, 1, "result.json", {"returned": 10**5000, "logs": ["ok"], "pre": nested})
    assert rec.problems == [] and heard == []
    (finished,) = read_jsonl(rec.dir / "events.jsonl")
    assert finished["result"]["returned"].startswith("<integer of about 5001 digits")
    assert finished["result"]["cycle"] == ["<cycle: this list contains itself>"]

    # a file that cannot be written (here: closed under the recorder, like a disk that went away)
    rec.events._fh.close()
    for i in range(3):
        rec(ev.Notice(0, 0, "info", f"lost {i}"))
    (rec.dir / "attempts" / "000-2").write_text("a file where a directory should be")
    assert rec.write_attempt_file(0, 2, "code.py", "x") is None
    rec.write_summary({"ok": True})  # other files still work
    assert json.loads((rec.dir / "summary.json").read_text()) == {"ok": True}
    assert len(heard) == 2 and len(rec.problems) == 2  # once per file, not once per event
    assert "could not record events.jsonl" in heard[0] and "the run goes on" in heard[0]
    assert rec._reporter.failures == 4
    rec.close()


def test_read_jsonl_skips_torn_and_undecodable_lines(tmp_path: Path) -> None:
    path = tmp_path / "e.jsonl"
    path.write_bytes(b'{"a": "\xe2\x80\xa8 kept"}\n{"b": "\xff\xfe not utf-8"}\n{"torn": "\xe2\x80')
    records = read_jsonl(path)
    assert records[0] == {"a": "\u2028 kept"} and records[1]["b"].endswith("not utf-8") and len(records) == 2


# ---- a real run and its resume ---------------------------------------------------------------------------

PRINTS = "\\ud800 \\udfff \\x00 \\x1b[2J \\u2028 \\u2029 \\x85 \\r \\ufeff \\U0001F916 e\\u0301 \\u202e \\\\ \\\" \\x7f end"


def planner_reply(cube: str) -> str:
    """The box example with hostile output; its trailing comment holds real lone surrogates and U+2028 (the
    fake sends them as JSON escapes, as a model server may)."""
    return f'''```python
import math

SKILL_METADATA = {{"name": "put_cube_in_box", "description": "Pick up a cube and set it down inside the open box.", "tags": ["box"]}}

def run(robot, cube_name="{cube}"):
    print("H: {PRINTS}")
    robot.log("L: \\ud800 \\u2028 \\x85 \\x1b[31m red")
    box = robot.get_observation()["box"]
    size = robot.get_observation()["objects"][cube_name]["size"]
    bx, by, floor_z = box["position"]
    if not skills.call("pick_and_place_cube", cube_name=cube_name, target_xy=[bx, by], target_z=floor_z + size[2] / 2):
        return False
    p = robot.get_object_position(cube_name)
    return abs(p[0] - bx) < box["size"][0] / 2 and abs(p[1] - by) < box["size"][1] / 2
# the end \ud800 \udc80 \u2028 \x85
```'''


def task(name: str, cube: str) -> dict:
    return {"name": name, "description": f"Put {cube} in the box. {JOINED[:300]}",
            "checks": [{"check": "in_box", "obj": cube}, {"check": "unchanged", "except": [cube]}]}


def rvlab(home: Path, fake: FakeOllama, *args: str) -> subprocess.CompletedProcess:
    """`rvlab --auto` in this process, its output taken through streams a child's pipes would be (strict UTF-8
    stdout: text a real process could not print fails here too; tests/inprocess.py)."""
    return completed(["--auto", "--home", str(home), "--json", *args],
                     {"OLLAMA_HOST": fake.url, "RVLAB_LOOP__CRITIC": "when_unchecked",
                      "RVLAB_LOOP__REUSE": "plan"})  # both tasks planned: the hostile text reaches both prompts


def test_hostile_strings_through_a_run_and_its_resume(tmp_path: Path) -> None:
    tasks = tmp_path / "tasks.json"
    tasks.write_text(json.dumps({"tasks": [task("red_in_box", "cube_red"), task("blue_in_box", "cube_blue")]}))
    home = tmp_path / "home"
    with FakeOllama() as fake:
        fake.queue(Reply(text=planner_reply("cube_red")), Reply(text=planner_reply("cube_blue")))
        first = rvlab(home, fake, "--llm", "ollama", "--task-file", str(tasks), "--tasks", "1", "--retries", "1")
        assert first.returncode == 0, first.stderr[-3000:]
        (run_dir,) = list((home / "runs").iterdir())
        again = rvlab(home, fake, "--resume", str(run_dir), "--tasks", "2")
        assert again.returncode == 0, again.stderr[-3000:]
        assert fake.errors == [] and len(fake.chat_requests()) == 2
    for out in (first, again):
        assert "Traceback" not in out.stderr and "could not record" not in out.stderr
    summary = json.loads(again.stdout)
    assert [t["success"] for t in summary["tasks"]] == [True, True] and all(t["skill"] for t in summary["tasks"])

    events = read_jsonl(run_dir / "events.jsonl")
    assert (run_dir / "events.jsonl").read_bytes().count(b"\n") == len(events)  # nothing torn or split
    assert [e["kind"] for e in events].count("run_started") == 2  # the run and its resume
    logs = [line for e in events if e["kind"] == "execution_finished" for line in e["result"]["logs"]]
    assert sum(line.startswith("H: \\ud800 \\udfff \x00 \x1b[2J \u2028 \u2029 \x85 \r \ufeff \U0001F916")
               for line in logs) == 2
    assert sum(line.startswith("L: \\ud800 \u2028 \x85 \x1b[31m") for line in logs) == 2
    llm = read_jsonl(run_dir / "llm.jsonl")
    assert len(llm) == 2  # the hostile description reached the prompt and its record, surrogates and all
    assert all("\ud800" in r["prompt"] and "x\udc80y" in r["prompt"] and "\u202e" in r["prompt"]
               and "\x1b[2J" in r["prompt"] for r in llm)
    assert all("# the end \\ud800 \\udc80 \u2028 \x85" in r["completion"] for r in llm)  # escaped on arrival
    for attempt in ("000-1", "001-1"):
        text = (run_dir / "attempts" / attempt / "logs.txt").read_text(encoding="utf-8")
        assert text.startswith("H: \\ud800")
        (run_dir / "attempts" / attempt / "code.py").read_text(encoding="utf-8")
    final = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    assert len(final["tasks"]) == 2 and final["stopped"] is None
