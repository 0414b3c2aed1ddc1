"""The Lab's side facing the loop (`LabEvents`, mixed into LabScreen): the loop's questions
(`handle_request`), events (`handle_event`, each a line in the robot log and a change to a panel), streamed
tokens and rendered frames, as the app hands them over.

Separate from lab.py because this is one direction of traffic, loop to panels, and most of it is the wording of
the log; the person's answers are `lab_actions.LabActions`, the panels and the status line are lab.py's.
"""

from __future__ import annotations

from typing import Any

from textual.widgets import Button

from rvlab.agents.llm.base import backend_label
from rvlab.events import (CodeReady, DecompositionReady, Event, ExecutionFinished, ExecutionStarted, LLMCalled,
                          LogLine, Notice, ProposalReady, ReflectionReady, RunFinished, RunStarted, SkillStored,
                          StateChanged, TaskFinished, VerdictReady)
from rvlab.tui.bridge import Request
from rvlab.tui.errors import sandbox_problem
from rvlab.tui.history import task_number


class LabEvents:
    """What the loop tells the Lab (a mixin: `self` is the LabScreen)."""

    def handle_request(self, request: Request) -> None:
        self.request = request
        self.task_id = request.task_id
        if request.attempt:
            self.attempt = request.attempt
        p = request.payload
        if request.kind == "proposal":
            self.task_card.show(p["proposal"], request.task_id)
        elif request.kind == "code":
            self._code_request(request)
        elif request.kind == "verdict":
            self._show_verdict(p["verdict"], request.attempt)
        elif request.kind == "store":
            self._open_store(request)
        self._show_state()
        self.refresh_bindings()

    def _code_request(self, request: Request) -> None:
        """Generated code to review, or the person's own edit back from the loop's validation: then the
        edit stays in the editor, which opens at the line of the problem; it is never replaced by new code
        unless the person asks (g), and ctrl+o goes back to the planner's code."""
        code, problems = request.payload.get("code", ""), list(request.payload.get("problems") or [])
        refused = self.sent_edit is not None and code == self.sent_edit and bool(problems)
        self.sent_edit = None
        self.refusal_at = None  # the refusal's notice (posted before this request) has been handled
        if not refused:
            self.generated_code, self.refused_edit = code, None
            if code != self.code.code:
                self.code.set_code(code, request.attempt, problems)
            else:
                self.code.set_problems(problems)
            self.code.editable = True
            return
        self.refused_edit = code
        self.code.editable = True
        line = self.code.point_at_problem(problems)
        self.log_view.warning("your edited code was not run" + (f" (the problem is at line {line})" if line else "")
                              + ": fix it and ctrl+r, or ctrl+o drops your edit, g regenerates, s skips")

    def _show_verdict(self, verdict: dict[str, Any], attempt: int) -> None:
        """The verdict of `attempt`, with how the attempt ended (a stopped one was not judged) and the task's
        checks, so a verdict without check results is not mistaken for a task without checks."""
        ended = str((self.last_result or {}).get("ended", ""))
        planned = (self.task_card.proposal or {}).get("checks") or []
        self.verdict.show(verdict, attempt=attempt or self.attempt, ended=ended, planned=planned)

    def _next_attempt(self, attempt: int) -> None:
        """The loop moved on to `attempt`: the verdict of an earlier one no longer belongs on screen."""
        if attempt:
            self.attempt = attempt
            if self.verdict.attempt and attempt > self.verdict.attempt:
                self.verdict.clear()

    def request_done(self) -> None:
        if self.focused is not None and self.focused.id == "editor":
            self.set_focus(None)
        self.code.editable = False
        self.request = None
        self._show_state()
        self.refresh_bindings()

    def handle_tokens(self, runs: list[tuple[str, str]]) -> None:
        for role, text in runs:
            if role == "planner":
                self.code.stream(text, self.attempt)
            elif role == "curriculum":
                self.task_card.stream(text)
            elif role == "critic":
                self.verdict.stream(text)

    def handle_frame(self, observation: dict[str, Any], strips: Any) -> None:
        if strips is not None:
            self.world.set_strips(strips)
        self.objects.update_observation(observation)

    def handle_event(self, event: Event) -> None:
        log = self.log_view
        if isinstance(event, RunStarted):
            self.context = f"{event.backend} · {event.scene} · run {event.run_id}"
            log.info(f"run {event.run_id} started: backend {event.backend}, scene {event.scene}, models "
                     + ", ".join(f"{k}={v}" for k, v in sorted(event.models.items())))
        elif isinstance(event, StateChanged):
            self._next_attempt(event.attempt)
            text = event.state.replace("_", " ") + (f": {event.detail}" if event.detail else "")
            self.set_loop_state(text)
            return
        elif isinstance(event, ProposalReady):
            self.task_id, self.attempt, self.last_result = event.task_id, 0, None
            self.task_card.show(event.proposal, event.task_id)
            self.verdict.clear()
            self.code.reset()
            log.info(f"task {task_number(event.task_id)} proposed: {event.proposal.get('name', '?')}")
        elif isinstance(event, DecompositionReady):
            self.task_card.show_decomposition(event.decomposition, event.task_id)
            goals = event.decomposition.get("subgoals") or []
            log.info(f"task {task_number(event.task_id)} decomposed into {len(goals)} sub-goal(s)")
        elif isinstance(event, LLMCalled):
            log.info(f"{event.role}: {backend_label(event.backend, event.model)} {event.prompt_tokens}+"
                     f"{event.completion_tokens} tokens, {event.latency_s:.1f} s")
        elif isinstance(event, CodeReady):
            self._next_attempt(event.attempt)
            if self.sent_edit is not None and event.code == self.sent_edit:
                self.code.set_problems(event.problems)  # the person's edit, validated: keep the editor as it is
                # refused: the loop's warning notice that follows is said by `_code_request`'s line, with the
                # problem's line and the keys that go on, so it is not logged a second time
                self.refusal_at = (event.task_id, event.attempt) if event.problems else None
            else:
                self.code.set_code(event.code, event.attempt, event.problems)
            for p in event.problems:
                log.warning(p)
        elif isinstance(event, ExecutionStarted):
            self.executing = True
            self.attempt = event.attempt or self.attempt
            self.last_result = None
            self.query_one("#stop", Button).disabled = False
            self.verdict.clear()
            log.info(f"running {event.skill_name} (attempt {event.attempt})")
        elif isinstance(event, LogLine):
            log.robot(event.text)
        elif isinstance(event, ExecutionFinished):
            self._execution_finished(event.result)
        elif isinstance(event, VerdictReady):
            self._show_verdict(event.verdict, event.attempt)
            v = event.verdict
            (log.success if v.get("success") else log.error)(
                f"verdict: {'success' if v.get('success') else 'failure'}" + (f" ({v['reason']})" if v.get("reason")
                                                                              else ""))
        elif isinstance(event, ReflectionReady):
            r = event.reflection
            log.info(f"reflection: {r.get('root_cause') or r.get('analysis') or ''}")
            for fix in r.get("suggested_fixes") or []:
                log.info(f"  fix: {fix}")
        elif isinstance(event, SkillStored):
            log.success(f"stored skill {event.name}@{event.version}")
            self.app.notify(f"stored {event.name}@{event.version} in the library", title="skill stored")
        elif isinstance(event, TaskFinished):
            s = event.summary
            ok = s.get("success")
            ended = s.get("ended") or s.get("status")
            (log.success if ok else log.warning)(f"task {task_number(event.task_id)} {s.get('name') or ''} finished: "
                                                 f"{'success' if ok else 'no success'}"
                                                 + (f" ({ended})" if ended and ended != "success" else "")
                                                 + (f", stored {s['skill']}" if s.get("skill") else ""))
        elif isinstance(event, RunFinished):
            s = event.summary
            keys = ("success_rate", "first_attempt_rate", "tokens_total", "llm_calls", "exec_wall_s", "wall_s")
            log.info("run finished: " + ", ".join(f"{k.replace('_', ' ')} {s[k]}" for k in keys if k in s))
        elif isinstance(event, Notice):
            if event.level == "warning" and self.refusal_at == (event.task_id, event.attempt):
                self.refusal_at = None  # the refusal's notice: `_code_request` logs the refusal once
            else:
                {"error": log.error, "warning": log.warning}.get(event.level, log.info)(event.text)
        self._show_state()
        self.refresh_bindings()

    def _execution_finished(self, result: dict[str, Any]) -> None:
        log = self.log_view
        self.executing = False
        self.last_result = result
        self.query_one("#stop", Button).disabled = True
        ended = str(result.get("ended", ""))
        error = result.get("error")
        if result.get("ok") or ended == "returned":
            log.success(f"skill returned {result.get('returned')!r} after {result.get('sim_time_s', 0):.1f} s "
                        f"simulated, {result.get('wall_time_s', 0):.1f} s wall")
        else:
            where = ""
            if isinstance(error, dict):
                where = f" at line {error['line']}" if error.get("line") else ""
                log.error(f"{ended}: {error.get('type', 'error')}{where}: {error.get('message', '')}")
            else:
                log.error(f"skill ended: {ended}")
        problem = sandbox_problem(result)
        if problem is not None:
            self.app.notify(f"{problem.message}\nfix: {problem.fix}" if problem.fix else problem.message,
                            title=problem.title, severity="information" if ended == "stopped" else "warning",
                            timeout=8)
        if ended not in ("returned", "") and isinstance(result.get("pre"), dict):
            self.app.show_observation(result["pre"])  # the world was restored to this
            log.info("world restored to the state before the attempt")
        elif isinstance(result.get("post"), dict):
            self.app.show_observation(result["post"])
