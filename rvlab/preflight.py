"""Checks a run can make before its first task, so bad input costs one line and exit 2, not a traceback after
minutes of work or a run that learns skills it cannot store.

Numbers in range are `rvlab.config.validate`'s job (every layer goes through it); the library lock is taken by
the run itself (`SkillLibrary.hold`, waiting `library.lock_wait_s`). What is left needs the world outside the
settings: the scene file, a task file and a Qdrant server.
"""

from __future__ import annotations

from rvlab.config import Settings

QDRANT_PROBE_TIMEOUT_S = 5.0


class PreflightError(ValueError):
    """A setting names something that is not there; the message names the option and what to do."""


def check_scene(settings: Settings) -> None:
    """The scene (name or path) loads and, with a seed, can be laid out."""
    from rvlab.sim.scene import SceneError, load_scene

    try:
        load_scene(settings.sim.scene, settings.sim.seed)
    except SceneError as exc:
        raise PreflightError(f"--scene: {exc}") from None


def check_qdrant(settings: Settings, timeout_s: float = QDRANT_PROBE_TIMEOUT_S) -> None:
    """A `library.qdrant_url` must answer as a Qdrant server does (its root returns its version)."""
    url = settings.library.qdrant_url
    if not url:
        return
    import httpx

    headers = {"api-key": settings.library.qdrant_api_key} if settings.library.qdrant_api_key else {}
    fix = "start the server, or drop --qdrant-url (library.qdrant_url) to use the embedded library"
    try:
        reply = httpx.get(url.rstrip("/") + "/", headers=headers, timeout=timeout_s)
    except httpx.HTTPError as exc:
        reason = str(exc) or type(exc).__name__
        raise PreflightError(f"--qdrant-url {url}: no Qdrant server answers ({reason}); {fix}") from None
    if reply.status_code in (401, 403):
        raise PreflightError(f"--qdrant-url {url}: the server refused the API key (HTTP {reply.status_code}); "
                             "set library.qdrant_api_key or QDRANT_API_KEY")
    try:
        body = reply.json()
    except ValueError:
        body = None
    if reply.status_code != 200 or not isinstance(body, dict) or "version" not in body:
        raise PreflightError(f"--qdrant-url {url}: answers HTTP {reply.status_code} but not as a Qdrant server "
                             f"does; {fix}")


def check_task_file(settings: Settings) -> None:
    """A `loop.task_file` every task of which can start (`tasks.given.load_runnable`: it reads, its scenes load,
    its checks name known predicates and objects and can hold together), for the lab as for `--auto`."""
    if not settings.loop.task_file:
        return
    from rvlab.tasks.given import load_runnable
    from rvlab.tasks.taskfile import TaskFileError

    try:
        load_runnable(settings.loop.task_file, settings.sim.scene, settings.sim.seed)
    except TaskFileError as exc:
        raise PreflightError(str(exc)) from None


def check_run(settings: Settings) -> None:
    """Everything a run can check before its first task (each is cheap: a TOML parse, one HTTP request);
    raises PreflightError with one line."""
    check_scene(settings)
    check_task_file(settings)
    check_qdrant(settings)
