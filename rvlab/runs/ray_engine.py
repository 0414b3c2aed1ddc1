"""`rvlab eval --engine ray`: each run of an evaluation is one Ray task, gathered into the same directory.

Why Ray: it is the established way to spread independent Python work over many machines (scheduling by
CPUs, retrying work whose worker died, a cluster started with one command), so an evaluation of tens of
runs per model is not bounded by one machine. Ray is an optional extra (`pip install 'rvlab[ray]'`); the
local engine needs none of it and stays the default.

A task runs `evaluate.execute_run`: the same child command, with its own home, as the local engine, so the
evaluation directory and its report do not depend on the engine.

Where the files go: a task writes the run's home at the path the driver planned (`<eval>/run-<i>`). When the
worker shares the driver's file system (a local Ray instance, or a cluster on a shared disk) that already is
the evaluation directory; the driver tells by a token file it writes there and the task reads. When it does
not, the worker makes the same absolute path on its own disk, gets the starting library's skill files and
the task file shipped with the task, and sends the home back as a tar archive that the driver unpacks in
place, so the directory and every path recorded in it come out the same either way.

Worker failure: Ray re-runs a task whose worker process died (a node lost, a worker killed) up to
`eval.ray_retries` times. The child is tied to its worker (it is killed when the worker dies,
PR_SET_PDEATHSIG), and a task first clears what an earlier attempt left in its home, so a retried run starts
from nothing and never shares its home with a stray child. A child that exits non-zero is an outcome, not
a failure, and is not retried (as with the local engine).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import dataclasses
import io
import logging
import os
import shutil
import signal
import sys
import tarfile
import tempfile
import uuid
from pathlib import Path
from typing import Any, Callable, TextIO

from rvlab.library import layout
from rvlab.runs.evaluate import EvalPlan, Progress, RunOutcome, execute_run, finished_line, write_plan

TOKEN_FILE = ".ray-token"
"""Written into the evaluation directory by the driver: a worker that can read it shares the driver's disk."""
PASSED_ENV = ("OLLAMA_HOST", "QDRANT_API_KEY", "OPENAI_API_KEY")
"""Besides RVLAB_*, the variables a child reads; passed from the driver so a cluster run uses its settings."""


class EngineUnavailable(RuntimeError):
    """Ray is not installed, or the cluster at --address cannot be reached; the message says which."""


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise EngineUnavailable("--engine ray needs Ray, which is not installed: pip install 'rvlab[ray]' "
                                "(or use the default --engine local)") from None
    return ray


def _die_with_parent() -> Callable[[], None] | None:
    """A preexec_fn that makes the child get SIGKILL when its parent (the Ray worker) dies; None off Linux."""
    if not sys.platform.startswith("linux"):
        return None
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    pr_set_pdeathsig = 1

    def preexec() -> None:
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL)

    return preexec


def _library_files(plan: EvalPlan) -> dict[str, bytes]:
    """The starting library's skill files by path relative to it (what `copy_library` would copy)."""
    if not plan.library:
        return {}
    files: dict[str, bytes] = {}
    for path in sorted((plan.library / layout.SKILLS_DIR).glob("*/*")):
        if path.is_file() and layout.VERSION_FILE_RE.match(path.name):
            files[str(path.relative_to(plan.library))] = path.read_bytes()
    return files


def _stage(plan: EvalPlan, staging: Path, library_files: dict[str, bytes], task_file: bytes | None) -> EvalPlan:
    """On a worker without the driver's disk: the starting library and task file, written under `staging`."""
    changes: dict[str, Any] = {}
    if plan.library and not plan.library.is_dir():
        for rel, data in library_files.items():
            target = staging / "library" / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        (staging / "library" / layout.SKILLS_DIR).mkdir(parents=True, exist_ok=True)
        changes["library"] = staging / "library"
    if plan.task_file and task_file is not None and not plan.task_file.is_file():
        target = staging / plan.task_file.name
        target.write_bytes(task_file)
        changes["task_file"] = target
    return dataclasses.replace(plan, **changes) if changes else plan


def _pack(home: Path) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        tar.add(home, arcname=".")
    return buffer.getvalue()


def run_task(plan: EvalPlan, index: int, token: str, library_files: dict[str, bytes], task_file: bytes | None,
             env: dict[str, str]) -> dict[str, Any]:
    """The body of one Ray task (a plain function, so it can be read and tested without Ray)."""
    home = plan.home(index)
    try:
        shared = (plan.out_dir / TOKEN_FILE).read_text(encoding="utf-8").strip() == token
    except OSError:
        shared = False
    notes: list[str] = []
    if home.exists():  # an earlier attempt of this run whose worker died: start again from nothing
        shutil.rmtree(home)
    staging = Path(tempfile.mkdtemp(prefix=f"rvlab-eval-run-{index}-"))
    try:
        run_plan = plan if shared else _stage(plan, staging, library_files, task_file)
        child_env = os.environ.copy() | env
        outcome = execute_run(run_plan, index, notes.append, preexec=_die_with_parent(), env=child_env)
        archive = None
        if not shared:
            archive = _pack(home)
            shutil.rmtree(home, ignore_errors=True)
    except OSError as exc:
        notes.append(f"eval: run {index}/{plan.runs} failed on its Ray worker: {exc}")
        return {"outcome": RunOutcome(index, plan.seed(index), str(home)), "archive": None, "notes": notes}
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return {"outcome": outcome, "archive": archive, "notes": notes}


def _unpack(home: Path, archive: bytes) -> None:
    if home.exists():
        shutil.rmtree(home)
    home.mkdir(parents=True)
    with tarfile.open(fileobj=io.BytesIO(archive), mode="r:gz") as tar:
        tar.extractall(home, filter="data")


def _driver_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k.startswith("RVLAB_") or k in PASSED_ENV}


def _connect(ray: Any, address: str) -> bool:
    """Join the cluster at `address`, or start a local Ray instance; True if this call started Ray."""
    if ray.is_initialized():
        return False
    try:
        ray.init(address=address or None, include_dashboard=False, log_to_driver=False,
                 logging_level=logging.WARNING)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"the Ray cluster at {address}" if address else "a local Ray instance"
        raise EngineUnavailable(f"--engine ray: cannot start or reach {where}: {str(exc).splitlines()[0]}") \
            from None
    return True


def run_eval_ray(plan: EvalPlan, err: TextIO | None = None) -> list[RunOutcome]:
    """Run the plan's runs as Ray tasks; progress as each finishes; Ctrl-C cancels them and re-raises.

    Ray prints the cluster's error messages (such as a worker that died) on stdout, which carries the
    command's result; while the runs go, stdout is sent to the progress stream instead."""
    err = err or sys.stderr
    with contextlib.redirect_stdout(err):
        return _run(plan, err)


def _run(plan: EvalPlan, err: TextIO) -> list[RunOutcome]:
    ray = import_ray()
    say = Progress(err)
    plan.out_dir.mkdir(parents=True, exist_ok=True)
    write_plan(plan, [])
    token = uuid.uuid4().hex
    token_path = plan.out_dir / TOKEN_FILE
    token_path.write_text(token, encoding="utf-8")
    started_here = _connect(ray, plan.ray_address)
    task = ray.remote(num_cpus=1, max_retries=plan.ray_retries, retry_exceptions=False)(run_task)
    library_files = _library_files(plan)
    task_file = plan.task_file.read_bytes() if plan.task_file else None
    refs: dict[Any, int] = {}
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        where = f"the cluster at {plan.ray_address}" if plan.ray_address else "a local Ray instance"
        say(f"eval: {plan.runs} run(s) submitted to {where} ({cpus:g} CPUs, one run per CPU; a run whose "
            f"worker dies is retried up to {plan.ray_retries} time(s))")
        env = _driver_env()
        refs = {task.remote(plan, i, token, library_files, task_file, env): i for i in range(1, plan.runs + 1)}
        outcomes: dict[int, RunOutcome] = {}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                outcomes[refs[ref]] = _gather(ray, plan, refs[ref], ref, say)
    except KeyboardInterrupt:
        for ref in refs:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        raise
    finally:
        token_path.unlink(missing_ok=True)
        if started_here:
            ray.shutdown()
    ordered = [outcomes[i] for i in range(1, plan.runs + 1)]
    write_plan(plan, ordered)
    return ordered


def _gather(ray: Any, plan: EvalPlan, index: int, ref: Any, say: Callable[[str], None]) -> RunOutcome:
    """A finished task's outcome, its home unpacked into the evaluation directory if it came as an archive."""
    try:
        result = ray.get(ref)
    except ray.exceptions.RayError as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        say(f"eval: run {index}/{plan.runs} failed on Ray after {plan.ray_retries} retries: {reason}")
        return RunOutcome(index, plan.seed(index), str(plan.home(index)))
    for note in result["notes"]:  # the child's echoed lines and "started" are old news once it has finished
        if not note.startswith("[run ") and " started (seed " not in note:
            say(note)
    outcome: RunOutcome = result["outcome"]
    if result["archive"] is not None:
        _unpack(plan.home(index), result["archive"])
    say(finished_line(plan, outcome))
    return outcome
