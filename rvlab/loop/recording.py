"""The loop's one seam to the run record (`rvlab.loop.recorder.RunRecorder`, or none).

The recorder is an event sink: it hears every event first and writes what an event carries on its own
(`result.json` with `logs.txt`, `pre.json` and `post.json` from `execution_finished`, `verdict.json` from
`verdict_ready`, `decomposition.json` from `decomposition_ready`, the final `summary.json` from
`run_finished`). What no event carries goes through the typed methods below, one per file, so the file names
and layouts the loop writes live in one place and a session without a recorder (`record_run=False`) needs no
`if recorder is not None` anywhere else: every method then does nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

from rvlab import events as ev

if TYPE_CHECKING:
    from rvlab.agents.curriculum import TaskProposal
    from rvlab.agents.prompts import LLMCall
    from rvlab.loop.ports import Recorder


class RunRecord:
    """Events and the files no event carries, for the recorder of one session (None: nothing is recorded)."""

    def __init__(self, recorder: Recorder | None) -> None:
        self.recorder = recorder

    @property
    def run_id(self) -> str:
        return self.recorder.run_id if self.recorder is not None else ""

    def __call__(self, event: ev.Event) -> None:
        """Every event, before anyone else hears it."""
        if self.recorder is not None:
            self.recorder(event)

    def llm_exchange(self, task_id: int, attempt: int, call: LLMCall) -> None:
        """One line of `llm.jsonl`: the prompt and completion (the `llm_called` event carries only counts)."""
        if self.recorder is None:
            return
        r = call.response
        self.recorder.llm.write({"task_id": task_id, "attempt": attempt, "role": call.role, "model": r.model,
                                 "backend": r.backend, "prompt": call.prompt,
                                 "prompt_tokens_estimate": call.prompt_tokens_estimate, "completion": r.text,
                                 "prompt_tokens": r.prompt_tokens, "completion_tokens": r.completion_tokens,
                                 "latency_s": r.latency_s, "extra": r.extra})

    def given_tasks(self, tasks: Sequence[Any]) -> None:
        """`tasks.json`: the tasks a person gave, which a resume re-reads whatever becomes of the task file."""
        if self.recorder is not None:
            self.recorder.write_file("tasks.json", {"tasks": [t.to_dict() for t in tasks]})

    def summary(self, make: Callable[[], dict[str, Any]]) -> None:
        """`summary.json` after a task, `make()` called only when recorded (the run's last summary comes with
        `run_finished`)."""
        if self.recorder is not None:
            self.recorder.write_summary(make())

    def approved_task(self, task_id: int, proposal: TaskProposal) -> None:
        """`attempts/<task>-0/task.json`: the task as approved (maybe edited), what a resume re-enters."""
        if self.recorder is not None:
            self._attempt_file(task_id, 0, "task.json", proposal.to_dict())

    def planned_code(self, task_id: int, attempt: int, code: str) -> None:
        """`code.py`: the attempt's code as the planner wrote it."""
        self._attempt_file(task_id, attempt, "code.py", code)

    def edited_code(self, task_id: int, attempt: int, generated: str, code: str) -> None:
        """An edit that runs: `generated.py` is what the planner wrote, `code.py` becomes what runs."""
        self._attempt_file(task_id, attempt, "generated.py", generated)
        self._attempt_file(task_id, attempt, "code.py", code)

    def verdict_decision(self, task_id: int, attempt: int, decision: dict[str, Any]) -> None:
        """`decision.json`: a verdict that was not simply accepted (override, reject, retry)."""
        self._attempt_file(task_id, attempt, "decision.json", decision)

    def store_decision(self, task_id: int, attempt: int, decision: dict[str, Any]) -> None:
        """`store_decision.json`: a verified skill that was not stored, and why."""
        self._attempt_file(task_id, attempt, "store_decision.json", decision)

    def kept_skill(self, task_id: int, attempt: int, source: str) -> Path | None:
        """`skill.py`: the skill exactly as it goes to the library; its path (None: not kept)."""
        return self._attempt_file(task_id, attempt, "skill.py", source)

    def _attempt_file(self, task_id: int, attempt: int, name: str, content: Any) -> Path | None:
        if self.recorder is None:
            return None
        return self.recorder.write_attempt_file(task_id, attempt, name, content)
