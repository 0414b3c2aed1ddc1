"""The learning loop: propose -> (approve) -> retrieve -> write code -> (approve) -> run sandboxed -> verify
-> (approve) -> store, or reflect and retry.

One object drives every run, headless or in the lab. Its only output is typed events (`rvlab.events`); its
only input is an approval policy (`rvlab.approval`). It holds no UI code. Cancelling at any point leaves
the world restored (the sandbox restores it on every non-returned ending) and the library consistent
(skills are stored with one atomic write, after the verdict).

The package, one job a module (docs/ARCHITECTURE.md, "Loop states and approval"):
    run_state.py   TaskStats, CurriculumMemory, ResumePoint: what a run counts and remembers
    ports.py       Protocols for the world, sandbox runner, library and recorder, as the loop uses them
    recording.py   RunRecord: the one seam to the run directory (events, and the files no event carries)
    plumbing.py    STATES, Cancelled, LoopContext: what every stage shares (events out, states, cancellation,
                   LLM call accounting)
    proposing.py   Proposer: the task, from the curriculum (ladder or LLM) or a person, in its scene
    attempts.py    Attempts: retrieval, sub-goals, direct reuse, planner and code review, attempt after attempt
    direct_reuse.py  the code of a task verified library skills cover (their calls), built with no model call
    judging.py     Judge: one attempt, run and judged (sandbox, checks, critic, verdict policy, review, feedback)
    storing.py     Storer: a verified skill into the library (sameness, naming, provenance)
    learning.py    LearningLoop: the run and one task, composing the stages
    session.py     Session and build_session: the wiring
"""

from rvlab.loop.learning import LearningLoop
from rvlab.loop.plumbing import STATES, Cancelled, Emit
from rvlab.loop.run_state import CurriculumMemory, ResumePoint, TaskStats
from rvlab.loop.session import Session, _given_tasks, build_session

__all__ = ["STATES", "Cancelled", "CurriculumMemory", "Emit", "LearningLoop", "ResumePoint", "Session",
           "TaskStats", "build_session"]
