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

A malformed --address (no port, a port that is no number, `head.example`): a usage error, said before Ray is
imported (`address_problem`, exit 2), since Ray would only reject it from ray.init or after trying to connect.
An unreachable --address: Ray's own connect keeps retrying for minutes (a GCS address) or 30 s (ray://)
before it gives up, so the driver first opens a plain TCP connection to the address itself
(`check_address`) and stops at once, with one line naming the address, when nothing answers there.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import dataclasses
import importlib.util
import io
import logging
import os
import shutil
import signal
import socket
import sys
import tarfile
import tempfile
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Callable, TextIO

from rvlab.library import dirlayout
from rvlab.runs.evaluate import EvalPlan, Progress, RunOutcome, execute_run, finished_line, write_plan

TOKEN_FILE = ".ray-token"
"""Written into the evaluation directory by the driver: a worker that can read it shares the driver's disk."""
PASSED_ENV = ("OLLAMA_HOST", "QDRANT_API_KEY", "OPENAI_API_KEY")
"""Besides RVLAB_*, the variables a child reads; passed from the driver so a cluster run uses its settings."""


PROBE_TIMEOUT_S = 3.0
"""How long `check_address` waits for the host name to resolve and for the address to accept a TCP
connection. Ray's own connect to an address where no cluster runs keeps retrying for minutes (a GCS
address) or 30 s (ray://) before it fails; a Ray head that is up accepts a connection in milliseconds,
even across a data centre, so a few seconds tell a wrong or down address from a slow network."""
GCS_PORT = 6379
"""The port of a Ray head's GCS (`ray start --head` without --port): the HOST:PORT form of --address."""
CLIENT_PORT = 10001
"""The Ray Client server's port on a head (--ray-client-server-port's default): ray://HOST[:PORT]."""
LOCAL_ADDRESSES = ("", "auto", "local")
"""--address values that are not a network address: start a local Ray instance, or find the cluster this
machine is part of (RAY_ADDRESS, or the one `ray start` recorded); Ray handles these itself."""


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
    for path in sorted((plan.library / dirlayout.SKILLS_DIR).glob("*/*")):
        if path.is_file() and dirlayout.VERSION_FILE_RE.match(path.name):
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
        (staging / "library" / dirlayout.SKILLS_DIR).mkdir(parents=True, exist_ok=True)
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


def _split_address(address: str) -> tuple[str, int, bool] | None:
    """(host, port, ray client?) of a HOST:PORT or ray://HOST[:PORT] address; None for a value this cannot
    read (auto, local, another scheme, no port, a port that is no number in 1-65535): `address_problem` says
    which of those Ray can take (auto, local, another scheme's module) and refuses the rest."""
    address = address.strip()
    client = False
    if "://" in address:
        scheme, address = address.split("://", 1)
        if scheme != "ray":
            return None
        client = True
        address = address.split("/", 1)[0]
    if address.startswith("["):  # [IPv6]:PORT
        host, sep, rest = address[1:].partition("]")
        if not sep or (rest and not rest.startswith(":")):
            return None
        port_text = rest[1:]
    elif address.count(":") == 1:
        host, port_text = address.split(":")
    elif ":" not in address:
        host, port_text = address, ""
    else:
        return None
    if not host or (not port_text and not client):
        return None
    try:
        port = int(port_text) if port_text else CLIENT_PORT
    except ValueError:
        return None
    return (host, port, client) if 0 < port < 65536 else None


ADDRESS_FORMS = (f"HOST:PORT (a Ray head's GCS port, {GCS_PORT} by default; [IPv6]:PORT), "
                 f"ray://HOST[:PORT] (its Ray Client port, {CLIENT_PORT} by default), auto or local")
"""What --address may be, in words (`address_problem` says a value is none of them)."""


def address_problem(address: str, flag: str = "--address") -> str | None:
    """None when `address` has a form Ray can join or handles itself (auto, local, empty, or `module://...`
    for an installed module, which Ray hands the address to), else one line naming `flag` and what is
    allowed. With an empty or `auto` address, RAY_ADDRESS (which Ray then uses) is the value checked.

    A usage error, checked before Ray is imported: Ray rejects a malformed address only from ray.init, once
    the evaluation has begun, and one whose port is no number or out of range only after trying to connect."""
    shown = repr(address)
    if address.strip() in ("", "auto") and os.environ.get("RAY_ADDRESS", "").strip():
        address = os.environ["RAY_ADDRESS"].strip()
        shown = f"RAY_ADDRESS={address!r} (which Ray uses for an empty or auto {flag})"
    value = address.strip()
    if value in LOCAL_ADDRESSES or _split_address(value) is not None:
        return None
    scheme = value.split("://", 1)[0] if "://" in value else None
    if scheme and scheme not in ("ray", "http", "https") and scheme.isidentifier():
        with contextlib.suppress(ImportError, ValueError):
            if importlib.util.find_spec(scheme) is not None:
                return None  # e.g. anyscale://...: Ray passes the address to that module's ClientBuilder
    return f"{flag}: {shown} is not a Ray address; give {ADDRESS_FORMS}"


def _resolve(host: str, port: int, timeout: float) -> list[tuple] | str:
    """The host's socket addresses, or why there are none; waits at most `timeout` (getaddrinfo has no
    timeout of its own, and a DNS server that does not answer holds it for much longer)."""
    result: list[Any] = []

    def lookup() -> None:
        try:
            result.append(socket.getaddrinfo(host, port, type=socket.SOCK_STREAM))
        except (OSError, UnicodeError) as exc:
            result.append(exc)

    worker = threading.Thread(target=lookup, name="rvlab-ray-address-lookup", daemon=True)
    worker.start()
    worker.join(timeout)
    if not result:
        return f"the host name {host} did not resolve within {timeout:g} s"
    if isinstance(result[0], BaseException):
        return f"the host name {host} does not resolve"
    return [info[4] for info in result[0]] or f"the host name {host} does not resolve"


def _loopback(host: str) -> bool:
    return host == "localhost" or host.startswith("127.") or host in ("::1", "0:0:0:0:0:0:0:1")


def _probe(host: str, port: int, timeout: float) -> str | None:
    """None if `host:port` accepts a TCP connection within `timeout`, else why not (a short clause)."""
    candidates = [host]
    ray = sys.modules.get("ray")  # the driver has imported it; this does not pay for the import itself
    if _loopback(host) and ray is not None:  # Ray connects to this machine's own IP in place of a loopback one
        with contextlib.suppress(Exception):
            candidates.append(ray.util.get_node_ip_address())
    deadline = time.monotonic() + timeout
    reason = None
    for candidate in candidates:
        addresses = _resolve(candidate, port, max(deadline - time.monotonic(), 0.1))
        if isinstance(addresses, str):
            reason = reason or addresses
            continue
        for sockaddr in addresses:
            left = deadline - time.monotonic()
            if left <= 0:
                return reason or f"no answer within {timeout:g} s"
            family = socket.AF_INET6 if len(sockaddr) == 4 else socket.AF_INET
            try:
                with socket.socket(family, socket.SOCK_STREAM) as sock:
                    sock.settimeout(left)
                    sock.connect(sockaddr)
                return None
            except socket.timeout:
                reason = reason or f"no answer within {timeout:g} s"
            except ConnectionRefusedError:
                reason = reason or "nothing listens on that port (connection refused)"
            except OSError as exc:
                reason = reason or (exc.strerror or str(exc)).lower()
    return reason or f"no answer within {timeout:g} s"


def check_address(address: str, timeout: float = PROBE_TIMEOUT_S) -> None:
    """Raise EngineUnavailable, with one line naming the address and what to check, when nothing answers a
    TCP connection at --address (or at RAY_ADDRESS, which Ray uses for an empty or `auto` --address).
    auto, local and empty otherwise pass untouched: Ray finds or starts the instance and says if it cannot."""
    shown = address
    if address.strip() in ("", "auto") and os.environ.get("RAY_ADDRESS", "").strip():
        address = os.environ["RAY_ADDRESS"].strip()
        shown = f"{address} (from RAY_ADDRESS)"
    if address.strip() in LOCAL_ADDRESSES:
        return
    parts = _split_address(address)
    if parts is None:
        return
    host, port, client = parts
    reason = _probe(host, port, timeout)
    if reason is None:
        return
    kind = (f"its Ray Client port ({CLIENT_PORT} unless the head set --ray-client-server-port)" if client
            else f"its GCS port ({GCS_PORT} unless the head set --port)")
    raise EngineUnavailable(f"--engine ray: cannot reach the Ray cluster at {shown}: {reason}; check that a Ray "
                            f"head runs on {host} (`ray start --head` there) and that port {port} is {kind} "
                            f"and open from this machine")


def _connect(ray: Any, address: str) -> bool:
    """Join the cluster at `address`, or start a local Ray instance; True if this call started Ray."""
    if ray.is_initialized():
        return False
    check_address(address)
    try:
        ray.init(address=address or None, include_dashboard=False, log_to_driver=False,
                 logging_level=logging.WARNING)
    except Exception as exc:  # ConnectionError, ValueError, and a plain Exception for a node that did not start
        with contextlib.suppress(Exception):  # stop what a failed start left running
            ray.shutdown()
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
    started_here = _connect(ray, plan.ray_address)  # first: a cluster that cannot be reached leaves no directory
    token_path = plan.out_dir / TOKEN_FILE
    refs: dict[Any, int] = {}
    try:
        plan.out_dir.mkdir(parents=True, exist_ok=True)
        write_plan(plan, [])
        token = uuid.uuid4().hex
        token_path.write_text(token, encoding="utf-8")
        task = ray.remote(num_cpus=1, max_retries=plan.ray_retries, retry_exceptions=False)(run_task)
        library_files = _library_files(plan)
        task_file = plan.task_file.read_bytes() if plan.task_file else None
        cpus = ray.cluster_resources().get("CPU", 0)
        from rvlab.progress import StatusLine

        # runs done, the time so far and the time left, one run per CPU at a time (rvlab.progress)
        say.status = StatusLine(err, "eval", total=plan.runs, unit="run", parallel=max(1, int(cpus)))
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
                say.status.finish_one(outcomes[refs[ref]].duration_s)
    except KeyboardInterrupt:
        for ref in refs:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        raise
    finally:
        if say.status is not None:
            say.status.close()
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
