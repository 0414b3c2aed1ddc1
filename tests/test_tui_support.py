"""Shared helpers for the lab's tests (no tests here): a fake session whose loop emits the real event types
and asks the approval policy like the real loop, a small in-memory library, and Pilot helpers."""

from __future__ import annotations

import asyncio
import copy
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from rvlab import events as ev

OBS = {
    "ee_position": [0.307, 0.0, 0.485], "gripper_width": 0.08,
    "joint_positions": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], "holding": None,
    "objects": {"cube_red": {"position": [0.45, -0.2, 0.025], "yaw": 0.0, "size": [0.05, 0.05, 0.05],
                             "color": "red", "shape": "box"},
                "cube_green": {"position": [0.55, -0.1, 0.025], "yaw": 0.0, "size": [0.05, 0.05, 0.05],
                               "color": "green", "shape": "box"}},
    "box": None, "sim_time_s": 0.0,
}

PROPOSAL = {"name": "move_red_cube", "description": "Move the red cube to (0.5, 0.1).",
            "success_criteria": "cube_red within 1 cm of (0.5, 0.1)",
            "checks": [{"check": "near_xy", "obj": "cube_red", "xy": [0.5, 0.1], "tol": 0.01}],
            "difficulty": 1, "required_skills": ["pick_and_place_cube"], "source": "curriculum"}

CODE = '''SKILL_METADATA = {"name": "move_red_cube", "description": "Move the red cube.", "tags": ["move"]}


def run(robot, x=0.5, y=0.1):
    robot.log("moving")
    return True
'''


@dataclass
class FakeRecord:
    name: str
    version: int
    description: str
    tags: list[str] = field(default_factory=list)
    uses: int = 0
    successes: int = 0
    last_verified: Any = None
    kwargs: list[Any] = field(default_factory=list)
    calls: list[str] = field(default_factory=list)
    source: str = ""

    @property
    def ref(self) -> str:
        return f"{self.name}@{self.version}"

    @property
    def status(self) -> str:
        return "unverified"


@dataclass
class FakeHit:
    name: str
    version: int
    score: float
    description: str
    tags: list[str]


class FakeLibrary:
    def __init__(self) -> None:
        self.root = "/tmp/fake-library"
        self.records = {"pick_and_place_cube": FakeRecord("pick_and_place_cube", 1, "Pick a cube and place it.",
                                                          ["pick", "place"], source="def run(robot):\n    pass\n")}
        self._embedder = None

    def list(self) -> list[FakeRecord]:
        return [self.records[k] for k in sorted(self.records)]

    def get(self, ref: str, version: int | None = None) -> FakeRecord:
        return self.records[ref.split("@")[0]]

    def read_source(self, name: str, version: int) -> str:
        return self.records[name].source

    def search(self, query: str, k: int | None = None) -> list[FakeHit]:
        words = set(query.lower().split())
        hits = [FakeHit(r.name, r.version, len(words & set(r.description.lower().replace(".", "").split())) / 5,
                        r.description, r.tags) for r in self.records.values()]
        return sorted([h for h in hits if h.score > 0], key=lambda h: -h.score)[: k or 3]

    def add(self, name: str, description: str, code: str) -> FakeRecord:
        rec = FakeRecord(name, 1, description, source=code)
        self.records[name] = rec
        return rec


def _problems(code: str) -> list[str]:
    try:
        compile(code, "skill.py", "exec")
    except SyntaxError as exc:
        return [f"syntax error at line {exc.lineno}: {exc.msg}"]
    return []


class FakeLoop:
    """The loop's protocol with the approval policy and events, without a simulator or LLM."""

    def __init__(self, emit: Callable[[ev.Event], None], policy: Any, library: FakeLibrary,
                 exec_s: float = 0.3, n_tasks: int = 1, decomposition: dict[str, Any] | None = None) -> None:
        self.emit = emit
        self.policy = policy
        self.library = library
        self.exec_s = exec_s
        self.n_tasks = n_tasks
        self.decomposition = decomposition  # emitted as DecompositionReady once a proposal is approved
        self.state = "idle"
        self._stop = threading.Event()
        self._cancel = threading.Event()
        self.decisions: list[Any] = []
        self.ran_code: list[str] = []

    def _state(self, tid: int, att: int, state: str, detail: str = "") -> None:
        self.state = state
        self.emit(ev.StateChanged(tid, att, state=state, detail=detail))

    def run(self, n_tasks: int | None = None) -> dict[str, Any]:
        n = n_tasks or self.n_tasks
        self.emit(ev.RunStarted(0, 0, run_id="fake-run", backend="scripted", models={"planner": "scripted"},
                                scene="tabletop", seed=None, settings={}))
        done = ok = 0
        for tid in range(n):  # numbered from 0, as the real loop (shown from 1)
            if self._cancel.is_set():
                break
            success = self._task(tid)
            done += 1
            ok += bool(success)
        self.emit(ev.RunFinished(0, 0, summary={"tasks": done, "successes": ok}))
        return {"tasks": done, "successes": ok}

    def _task(self, tid: int) -> bool:
        self._state(tid, 0, "proposing")
        proposal = copy.deepcopy(PROPOSAL)
        while True:
            self.emit(ev.TokenStreamed(tid, 0, role="curriculum", text='{"name": '))
            self.emit(ev.ProposalReady(tid, 0, proposal=proposal))
            d = self.policy.review_proposal(tid, proposal)
            self.decisions.append(d)
            if d.action == "regenerate":
                proposal = dict(proposal, name=proposal["name"] + "_again")
                continue
            if d.action in ("skip", "stop"):
                self.emit(ev.TaskFinished(tid, 0, summary={"success": False, "status": d.action}))
                if d.action == "stop":
                    self._cancel.set()
                return False
            proposal = d.proposal or proposal
            break
        if self.decomposition is not None:
            self.emit(ev.DecompositionReady(tid, 0, decomposition=copy.deepcopy(self.decomposition)))
        for attempt in range(1, 4):
            self._state(tid, attempt, "planning")
            for piece in CODE.splitlines(keepends=True):
                self.emit(ev.TokenStreamed(tid, attempt, role="planner", text=piece))
            self.emit(ev.LLMCalled(tid, attempt, role="planner", model="scripted", backend="scripted",
                                   prompt_tokens=100, completion_tokens=50, latency_s=0.01))
            code = CODE if attempt == 1 else CODE.replace("moving", f"moving again {attempt}")
            self.emit(ev.CodeReady(tid, attempt, code=code, problems=[]))
            d = self.policy.review_code(tid, attempt, code, [])
            self.decisions.append(d)
            while d.action == "approve" and d.code and d.code != code and (problems := _problems(d.code)):
                # as the real loop: an edit that does not validate goes back to the person, never replaced
                self.emit(ev.CodeReady(tid, attempt, code=d.code, problems=problems))
                d = self.policy.review_code(tid, attempt, d.code, problems)
                self.decisions.append(d)
            if d.action != "approve":
                self.emit(ev.TaskFinished(tid, 0, summary={"success": False, "status": d.action}))
                if d.action == "stop":
                    self._cancel.set()
                return False
            code = d.code or code
            self.ran_code.append(code)
            result = self._execute(tid, attempt, code)
            checks = [{"name": "near_xy", "passed": result["ok"], "detail": "cube_red 0.004 m from (0.5, 0.1)",
                       "measured": {"distance": 0.004}, "check": PROPOSAL["checks"][0]}]
            if not proposal.get("checks"):  # as the real loop: a task without checks has a critic-only verdict
                checks = []
            verdict = {"success": result["ok"], "checks_passed": result["ok"], "critic_success": result["ok"],
                       "agreement": True, "policy": "checks_veto", "reason": "all checks passed" if result["ok"]
                       else "the attempt did not finish", "checks": checks,
                       "critic": {"success": result["ok"], "reasoning": "the cube is at the target", "confidence": 0.9}}
            if result["ended"] == "stopped":  # as the real loop: a stopped attempt is not judged at all
                verdict.update(checks=[], checks_passed=None, critic=None, critic_success=None, agreement=None,
                               reason="you stopped the attempt, so it was not judged; the world was restored")
            self.emit(ev.TokenStreamed(tid, attempt, role="critic", text='{"success": true'))
            self.emit(ev.VerdictReady(tid, attempt, verdict=verdict))
            d = self.policy.review_verdict(tid, attempt, verdict)
            self.decisions.append(d)
            success = verdict["success"]
            if d.action == "override":
                success = bool(d.success)
            elif d.action in ("reject", "retry"):
                self.emit(ev.ReflectionReady(tid, attempt, reflection={"analysis": "a", "root_cause": "wrong target",
                                                                        "suggested_fixes": ["use 0.5"]}))
                continue
            elif d.action == "stop":
                self._cancel.set()
                return False
            if success:
                sd = self.policy.review_store(tid, proposal["name"], proposal["description"])
                self.decisions.append(sd)
                if sd.action == "store":
                    rec = self.library.add(sd.name or proposal["name"], sd.description or "", code)
                    self.emit(ev.SkillStored(tid, attempt, name=rec.name, version=rec.version))
                self.emit(ev.TaskFinished(tid, 0, summary={"success": True}))
                return True
            if d.action == "override":
                self.emit(ev.TaskFinished(tid, 0, summary={"success": False}))
                return False
        self.emit(ev.TaskFinished(tid, 0, summary={"success": False}))
        return False

    def _execute(self, tid: int, attempt: int, code: str) -> dict[str, Any]:
        self._stop.clear()
        self._state(tid, attempt, "executing")
        self.emit(ev.ExecutionStarted(tid, attempt, skill_name=PROPOSAL["name"]))
        pre = copy.deepcopy(OBS)
        obs = copy.deepcopy(OBS)
        t0 = time.monotonic()
        ended = "returned"
        i = 0
        while time.monotonic() - t0 < self.exec_s:
            if self._stop.is_set() or self._cancel.is_set():
                ended = "stopped"
                break
            i += 1
            obs = copy.deepcopy(obs)
            obs["objects"]["cube_red"]["position"][1] += 0.01
            obs["sim_time_s"] = i * 0.05
            self.emit(ev.Frame(tid, attempt, observation=obs))
            if i % 5 == 1:
                self.emit(ev.LogLine(tid, attempt, text=f"moving step {i}"))
            time.sleep(0.01)
        result = {"ok": ended == "returned", "returned": True if ended == "returned" else None,
                  "error": None if ended == "returned" else {"type": "Stopped", "message": "stopped by the person"},
                  "logs": [], "pre": pre, "post": obs if ended == "returned" else pre, "sim_time_s": i * 0.05,
                  "wall_time_s": time.monotonic() - t0, "ended": ended}
        self.emit(ev.ExecutionFinished(tid, attempt, result=result))
        return result

    def cancel(self) -> None:
        self._cancel.set()
        self._stop.set()
        self.policy.cancel()

    def stop_attempt(self) -> None:
        self._stop.set()


@dataclass
class FakeRecorder:
    dir: Path  # the run directory (where the lab keeps a person's dropped code edits)


class SlowEmbedder:
    """An embedding model that takes `load_s` seconds to load (the real one took 12.5 s on a loaded box)."""

    def __init__(self, load_s: float) -> None:
        self.load_s = load_s
        self.loaded = False

    def load(self) -> None:
        time.sleep(self.load_s)
        self.loaded = True


class FakeSession:
    def __init__(self, emit: Callable[[ev.Event], None], policy: Any, llm: Any = None, run_dir: Path | None = None,
                 close_s: float = 0.0, embed_load_s: float | None = None, **kw: Any) -> None:
        self.llm = llm  # the session's LLM backend (the lab derives checks for typed tasks with it)
        self.library = FakeLibrary()
        if embed_load_s is not None:
            self.library.embedder = SlowEmbedder(embed_load_s)
        self.loop = FakeLoop(emit, policy, self.library, **kw)
        self.recorder = FakeRecorder(run_dir) if run_dir is not None else None
        self.close_s = close_s  # how long closing takes (the sandbox worker, the simulator, the record)
        self.closed = False

    def close(self) -> None:
        time.sleep(self.close_s)
        self.closed = True


def fake_factory(**kw: Any) -> Callable[..., FakeSession]:
    made: list[FakeSession] = []

    def factory(settings: Any, emit: Callable[[ev.Event], None], policy: Any) -> FakeSession:
        session = FakeSession(emit, policy, run_dir=settings.runs_dir / f"fake-run-{len(made)}", **kw)
        made.append(session)
        return session

    factory.made = made  # type: ignore[attr-defined]
    return factory


async def wait_for(pilot: Any, cond: Callable[[], Any], timeout: float = 10.0, what: str = "condition") -> Any:
    """Let the app run until `cond()` is truthy; fail with `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() > deadline:
            import faulthandler
            import sys

            faulthandler.dump_traceback(file=sys.__stderr__, all_threads=True)  # where did it hang?
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        await asyncio.sleep(0.05)  # not pilot.pause: that never returns once the app has exited


async def click_when_shown(pilot: Any, selector: str, timeout: float = 10.0) -> None:
    """Click a widget once it is laid out (a click on a widget not yet drawn lands elsewhere)."""
    app = pilot.app
    await wait_for(pilot, lambda: app.screen.query(selector) and app.screen.query_one(selector).region.area > 0,
                   timeout, what=f"{selector} on the screen")
    await pilot.pause()
    await pilot.click(selector)


def stage(app: Any) -> str:
    return app.lab.stage


def async_test(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Run an async test function with asyncio (no pytest plugin needed); fixtures pass through."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        return asyncio.run(fn(*args, **kwargs))

    return wrapper
