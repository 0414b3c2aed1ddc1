"""Typed, layered settings: defaults < rvlab.toml (user config dir) < RVLAB_* environment < CLI flags.

One object carries every knob so that the CLI, the headless runner and the lab all see the same values,
and a run directory can record exactly what a run used.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, get_args, get_origin, get_type_hints

import platformdirs

from rvlab.choices import (
    ROLES,
    SETTING_CHOICES,
    Backend,
    CriticMode,
    CurriculumExample,
    CurriculumFallback,
    CurriculumSource,
    EvalEngine,
    PlannerExample,
    RequestExamples,
    ReflectionMode,
    ReuseMode,
    SceneReset,
    VerdictPolicy,
)
from rvlab.nesting import NestingError, loads_json, loads_toml
from rvlab.textsafe import echo

APP_NAME = "rvlab"
MAX_SEED = 2**32 - 1
"""The largest layout seed (`sim.seed`, a task file's `seed`): any integer would seed the layout, but one
nobody can read back is a typo."""

_PACKAGED_DATA = Path(__file__).resolve().parent / "_data"
REPO_ROOT = _PACKAGED_DATA if _PACKAGED_DATA.is_dir() else _PACKAGED_DATA.parent.parent
"""Where `scenes/`, `prompts/` and `skills/` live: the copy inside the package in a wheel install (pyproject.toml
maps the folders to rvlab/_data/...), else the project checkout (an editable install or a source tree)."""
SCENES_DIR = REPO_ROOT / "scenes"  # scene TOMLs; held-out task suites in its suites/ folder


class ConfigError(ValueError):
    """A settings file, variable or flag has a bad value; the message names it and what is allowed.

    `key` (a dotted setting) and `detail` (the message without the key) are set by `validate`, so the CLI can
    name the flag the value came from instead (`--tasks: -1 must be at least 1`)."""

    def __init__(self, message: str, key: str = "", detail: str = "") -> None:
        super().__init__(message)
        self.key, self.detail = key, detail


def _bad(key: str, detail: str) -> ConfigError:
    return ConfigError(f"{key}: {detail}", key=key, detail=detail)


FENCE_END = "\n```\n"
"""A stop sequence for replies that end with a fenced block: a fence on a line of its own followed by more text.
It cannot match the opening ```python / ```json fence (no newline before it at the start of a reply, and a
language after it), nor anything inside JSON (newlines in JSON strings are escaped); the server leaves the stop
text out of the reply, so the block is simply unterminated, which the code and JSON extraction read as is."""


@dataclass
class RoleSettings:
    """LLM settings for one agent role. An empty model means: use `LLMSettings.model`."""

    model: str = ""
    temperature: float = 0.2
    max_tokens: int = 1000
    stop: list[str] = field(default_factory=list)  # stop sequences sent to the server (the reply ends before one)
    retry_temperature: float | None = None  # a re-ask's (the problems named); None: `temperature` again


def _default_roles() -> dict[str, RoleSettings]:
    # max_tokens: about twice the longest reply each role gave in the recorded small-model sessions (planner 657
    # tokens, reflection 311, curriculum 247, words 386 complete; the critic answers a short JSON verdict), so a
    # runaway reply stops early instead of generating for minutes; the stop ends a reply where its fenced block
    # ends. Words had 500: 7 of its 82 recorded replies (and half of rvlab bench words' with selectors) were cut
    # there mid-JSON and refused; the proposal schema bounds every text and list, so a reply ends anyway
    return {
        "curriculum": RoleSettings(temperature=0.7, max_tokens=500, stop=[FENCE_END]),
        "planner": RoleSettings(temperature=0.25, max_tokens=1500, stop=[FENCE_END]),
        "critic": RoleSettings(temperature=0.1, max_tokens=300, stop=[FENCE_END]),
        "reflection": RoleSettings(temperature=0.1, max_tokens=600, stop=[FENCE_END]),
        # words re-asks warmer: at 0.1 the 1.5B model gave the same reply to all three asks of 10 of the 13
        # generated phrasings it was asked three times for (rvlab bench words --no-rules, seed 11), problems named
        "words": RoleSettings(temperature=0.1, max_tokens=800, stop=[FENCE_END], retry_temperature=0.6),
    }


@dataclass
class LLMSettings:
    backend: Backend = "auto"  # the allowed values of this and every other choice: rvlab.choices
    model: str = "qwen2.5-coder:1.5b"
    ollama_host: str = "http://127.0.0.1:11434"
    ollama_num_ctx: int = 8192  # context window asked of Ollama (its default is small); 0 = server default
    # how long Ollama keeps the model loaded after each request (a Go duration like 30m or 1h, or seconds; -1 =
    # until the server stops; "" = the server's default of 5m): renewed by every call, so it spans the whole run
    # and a person's pause in the lab does not cost a reload
    ollama_keep_alive: str = "30m"
    openai_base_url: str = "http://127.0.0.1:28080/v1"
    openai_api_key: str = ""
    timeout_s: float = 300.0  # the longest wait for the next bytes of a reply (httpx's read timeout)
    # The most one LLM call may take from start to end, retries included: a server that trickles a token every
    # few seconds never trips timeout_s, so this is what bounds it.
    deadline_s: float = 1200.0
    # A reply may hold at most max_tokens x this many characters (thinking included), checked while it streams;
    # a server that ignores the token limit is cut off instead of filling memory and the run directory.
    reply_chars_per_token: int = 16
    retries: int = 2  # transient-failure retries per request
    record: str = ""  # write every exchange to this JSONL file
    replay: str = ""  # play exchanges back from this JSONL file
    structured_output: bool = True  # JSON-schema `format` for proposals and verdicts
    scripted_faults: str = ""  # comma list for the scripted backend: "bug_first", "wrong_verdict"
    roles: dict[str, RoleSettings] = field(default_factory=_default_roles)

    def role(self, name: str) -> RoleSettings:
        return self.roles[name]

    def model_for(self, name: str) -> str:
        return self.roles[name].model or self.model


@dataclass
class SimSettings:
    scene: str = "tabletop"
    seed: int | None = None
    speed: float = 1.0  # scales the Franka velocity/acceleration/jerk limits (0 < speed <= 1)
    realtime: float = 0.0  # 0 = flat out; 1.0 = pace simulated time at wall-clock speed (the lab)


@dataclass
class SandboxSettings:
    wall_timeout_s: float = 0.0  # 0 = derived: a little above the skill's simulated budget
    sim_budget_s: float = 120.0  # simulated seconds one attempt may use
    cpu_limit_s: int = 30
    memory_limit_mb: int = 512
    step_budget: int = 5_000_000
    max_output_chars: int = 20_000
    max_call_depth: int = 8


@dataclass
class LoopSettings:
    tasks: int = 9
    retries: int = 3  # attempts per task
    top_k: int = 3
    verdict_policy: VerdictPolicy = "checks_veto"  # how checks and critic combine (rvlab.agents.critic)
    scene_reset: SceneReset = "per_attempt"
    min_success: float = 0.0
    # llm (the curriculum agent proposes) | ladder (the built-in task ladder, no LLM call)
    curriculum: CurriculumSource = "llm"
    curriculum_example: CurriculumExample = "next_rung"  # next_rung (the ladder's next task for this scene) | fixed
    # calls (matched, cut to its calls where the sub-goals name every call; run() alone asked for) | matched (the
    # few-shot example closest to the task, a whole module) | fixed (stack)
    planner_example: PlannerExample = "calls"
    # similar | fixed: the request prompt (a person's words to checks) shows, besides its two examples, the two
    # generated examples most like the request (rvlab.agents.request_examples); README: measured
    request_examples: RequestExamples = "similar"
    # ladder (take the ladder's next task when every reply was invalid) | skip
    curriculum_fallback: CurriculumFallback = "ladder"
    # always | when_checks_fail: skip the reflection call when every check passed and only run() itself failed
    # (the feedback then names the fix; saves a call's tokens)
    reflection: ReflectionMode = "always"
    # when_it_decides | always | when_unchecked: when_it_decides asks the LLM critic only where the verdict policy
    # lets its answer change the verdict (with checks_veto: tasks without checks), so no call is spent that
    # decides nothing (10-20 s each with a small local model); always asks on every attempt
    critic: CriticMode = "when_it_decides"
    # direct | plan: direct tries a task whose sub-goals verified library skills cover with those calls first,
    # no planner call (issue 30); its failure is the feedback of a planned attempt. plan: the planner writes all
    reuse: ReuseMode = "direct"
    task_file: str = ""  # tasks from a file (rvlab.tasks.taskfile) instead of the curriculum; "" = curriculum
    store: bool = True  # store verified skills (False: verify only, e.g. `rvlab solve --no-store`)
    # a task with no checks is judged by the LLM critic alone (critic-only), which a small model cannot do: such a
    # success is counted apart and its skill is not stored as verified unless this is true
    store_critic_only: bool = False
    # attempts for a task without checks (at most loop.retries): each more is a planner, a critic and a reflection
    # call (4-5 min with the 1.5B model on 2 cores) judged by a critic that cannot tell success from failure
    critic_only_retries: int = 1
    # a person's words derived into checks by the model this many times; only a goal that more than half of the
    # derivations mean (rvlab.goals.agreement) is used, else the task has none: a wrong derivation a run verifies
    # without a word is worse than none. 1 = once, as always (each more is a words call)
    words_agreement: int = 1


@dataclass
class LibrarySettings:
    path: str = ""  # default: <home>/library
    qdrant_url: str = ""
    qdrant_api_key: str = ""
    # with qdrant_url: the server collection that is the shared library; every library directory naming the
    # same collection is a cache of it. "" = a collection of this library's own (named after its id)
    qdrant_collection: str = ""
    # a run finding the (embedded) library in use by another process waits this long before it refuses (exit 2)
    lock_wait_s: float = 0.0


@dataclass
class EvalSettings:
    """`rvlab eval`: where its runs execute (see rvlab/runs/ray_engine.py for the Ray engine)."""

    # local (processes on this machine, --jobs at a time) | ray (one Ray task per run)
    engine: EvalEngine = "local"
    ray_address: str = ""  # an existing Ray cluster, e.g. auto or HEAD:6379; "" starts a local instance
    ray_retries: int = 2  # a run whose Ray worker dies (node lost, worker killed) is started again this often


@dataclass
class Settings:
    home: str = ""  # data dir; default: platformdirs user data dir
    llm: LLMSettings = field(default_factory=LLMSettings)
    sim: SimSettings = field(default_factory=SimSettings)
    sandbox: SandboxSettings = field(default_factory=SandboxSettings)
    loop: LoopSettings = field(default_factory=LoopSettings)
    library: LibrarySettings = field(default_factory=LibrarySettings)
    eval: EvalSettings = field(default_factory=EvalSettings)

    @property
    def home_dir(self) -> Path:
        return Path(self.home).expanduser() if self.home else Path(platformdirs.user_data_dir(APP_NAME))

    @property
    def library_dir(self) -> Path:
        return Path(self.library.path).expanduser() if self.library.path else self.home_dir / "library"

    @property
    def runs_dir(self) -> Path:
        return self.home_dir / "runs"

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        if data["llm"]["openai_api_key"]:
            data["llm"]["openai_api_key"] = "***"
        if data["library"]["qdrant_api_key"]:
            data["library"]["qdrant_api_key"] = "***"
        return data


def config_dir() -> Path:
    return Path(platformdirs.user_config_dir(APP_NAME))


def config_file(environ: Mapping[str, str] | None = None) -> Path:
    """RVLAB_CONFIG, else rvlab.toml in the user config dir (RVLAB_CONFIG=/dev/null: no file at all)."""
    override = (os.environ if environ is None else environ).get("RVLAB_CONFIG")
    return Path(override) if override else config_dir() / "rvlab.toml"


def read_config_file(file: Path, explicit: bool = False) -> dict[str, Any]:
    """The file layer's TOML tables; {} when there is no file. A file named by RVLAB_CONFIG (`explicit`) must
    exist, so a typo in the variable is not silently a run with the defaults."""
    if str(file) == os.devnull:
        return {}
    if not file.is_file():
        if explicit:
            raise ConfigError(f"RVLAB_CONFIG={file}: no such file; create it, point RVLAB_CONFIG at an existing "
                              f"rvlab.toml, or unset it (RVLAB_CONFIG={os.devnull} reads no file)")
        return {}
    try:
        return loads_toml(file.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{file}: not valid TOML: {exc}") from None
    except NestingError as exc:
        raise ConfigError(f"{file}: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{file}: cannot be read ({exc})") from None


def _coerce(value: Any, typ: Any, where: str) -> Any:
    """Convert a TOML or environment value to the field's declared type, or say what was expected."""
    origin = get_origin(typ)
    if origin is Literal:  # one of rvlab.choices: read as a string, checked by `validate`
        return _coerce(value, str, where)
    args = [a for a in get_args(typ) if a is not type(None)]
    if origin is not None and type(None) in get_args(typ):  # Optional[X]
        if value in (None, "", "none", "None"):
            return None
        return _coerce(value, args[0], where)
    if typ is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("1", "true", "yes", "on", "0", "false", "no", "off"):
            return value.lower() in ("1", "true", "yes", "on")
        raise ConfigError(f"{where}: expected true or false, got {value!r}")
    if typ is int:
        if isinstance(value, bool):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        try:
            return int(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: expected an integer, got {value!r}") from None
    if typ is float:
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: expected a number, got {value!r}") from None
    if origin is list:
        return _string_list(value, where)
    if typ is str:
        if not isinstance(value, (str, int, float)):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return str(value)
    return value


def _string_list(value: Any, where: str) -> list[str]:
    """A list of strings from TOML, or from a variable as a JSON array (`["\\n```\\n"]`), one string, or "" (none)."""
    if isinstance(value, str):
        text = value.strip()
        if text.startswith("["):
            try:
                value = loads_json(text)
            except ValueError as exc:
                raise ConfigError(f"{where}: not a JSON array of strings: {exc}") from None
        else:
            value = [value] if value else []
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{where}: expected a list of strings, got {value!r}")
    return list(value)


def _apply(obj: Any, data: Mapping[str, Any], where: str, prefix: str = "") -> None:
    """Set `data` (nested tables) on `obj`. Errors name the source (`where`: a file, `environment NAME`) and
    the dotted key in it apart: `rvlab.toml: loop.retries: expected an integer` (`prefix`: the tables above)."""
    hints = get_type_hints(type(obj))
    for key, value in data.items():
        path = f"{prefix}{key}"
        if key not in hints:
            allowed = ", ".join(sorted(hints))
            raise ConfigError(f"{where}: unknown setting {path!r}; allowed{' in ' + prefix[:-1] if prefix else ''}: "
                              f"{allowed}")
        current = getattr(obj, key)
        if key == "roles" and isinstance(obj, LLMSettings):
            if not isinstance(value, Mapping):
                raise ConfigError(f"{where}: {path}: expected a table of roles")
            for role, role_data in value.items():
                if role not in ROLES:
                    raise ConfigError(f"{where}: {path}: unknown role {role!r}; roles are {', '.join(ROLES)}")
                _apply(current[role], role_data, where, f"{path}.{role}.")
        elif dataclasses.is_dataclass(current):
            if not isinstance(value, Mapping):
                raise ConfigError(f"{where}: {path}: expected a table")
            _apply(current, value, where, f"{path}.")
        else:
            setattr(obj, key, _coerce(value, hints[key], f"{where}: {path}"))


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """`{"loop": {"tasks": 9}}` -> `{"loop.tasks": 9}`: settings as dotted keys (as `set_dotted` takes them)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def set_dotted(settings: Settings, dotted: str, value: Any, where: str) -> None:
    """Set `llm.roles.planner.model`-style keys; used by the environment layer and CLI flags."""
    parts = dotted.split(".")
    data: dict[str, Any] = {}
    cursor = data
    for part in parts[:-1]:
        cursor = cursor.setdefault(part, {})
    cursor[parts[-1]] = value
    _apply(settings, data, where)


_ENV_ALIASES = {
    "RVLAB_HOME": "home",
    "OLLAMA_HOST": "llm.ollama_host",
    "QDRANT_API_KEY": "library.qdrant_api_key",
    "OPENAI_API_KEY": "llm.openai_api_key",
}


def _ollama_url(value: str) -> str:
    """OLLAMA_HOST may be `host`, `host:port` or a URL; Ollama's default port is 11434, not 80."""
    from urllib.parse import urlsplit

    url = value if "://" in value else "http://" + value
    parts = urlsplit(url)
    if parts.port is None and "://" not in value:
        url = f"{parts.scheme}://{parts.hostname}:11434{parts.path}"
    return url.rstrip("/")


def env_items(environ: Mapping[str, str]) -> list[tuple[str, str, str]]:
    """The environment layer as (variable, dotted key, value), in the order it is applied."""
    items = []
    for name, dotted in _ENV_ALIASES.items():
        if environ.get(name):
            value = environ[name]
            items.append((name, dotted, _ollama_url(value) if name == "OLLAMA_HOST" else value))
    for name, value in environ.items():
        if not name.startswith("RVLAB_") or name in _ENV_ALIASES or name == "RVLAB_CONFIG":
            continue
        # RVLAB_LLM__MODEL=... -> llm.model ; RVLAB_LLM__ROLES__PLANNER__MODEL -> llm.roles.planner.model
        items.append((name, name[len("RVLAB_"):].lower().replace("__", "."), value))
    return items


def _env_layer(settings: Settings, environ: Mapping[str, str]) -> None:
    for name, dotted, value in env_items(environ):
        set_dotted(settings, dotted, value, f"environment {name}")


_KEEP_ALIVE = re.compile(r"-?\d+(\.\d+)?|-?(\d+(\.\d+)?(ns|us|µs|ms|s|m|h))+")
"""What Ollama accepts as `keep_alive`: a Go duration, or a number of seconds."""


def validate(settings: Settings) -> None:
    """Cross-field checks with messages that say what is allowed."""
    for key, allowed in SETTING_CHOICES.items():
        section, name = key.split(".")
        value = getattr(getattr(settings, section), name)
        if value not in allowed:
            raise _bad(key, f"{value!r} is not one of {', '.join(allowed)}")
    if settings.sim.seed is not None and not 0 <= settings.sim.seed <= MAX_SEED:
        raise _bad("sim.seed", f"{echo(settings.sim.seed)} must be a layout seed from 0 to {MAX_SEED}")
    if not 0.0 < settings.sim.speed <= 1.0:
        raise _bad("sim.speed", f"{settings.sim.speed} must be in (0, 1]")
    if not settings.llm.deadline_s > 0:
        raise _bad("llm.deadline_s", f"{settings.llm.deadline_s:g} must be more than 0 seconds "
                   "(the most one LLM call may take, retries included)")
    if settings.library.lock_wait_s < 0:
        raise _bad("library.lock_wait_s", f"{settings.library.lock_wait_s:g} must be 0 (refuse at once) or "
                   "more seconds to wait for a library another process is using")
    if settings.llm.reply_chars_per_token < 1:
        raise _bad("llm.reply_chars_per_token", f"{settings.llm.reply_chars_per_token} must be at least 1 "
                   "(a reply may hold max_tokens x this many characters)")
    if settings.loop.tasks < 1:
        raise _bad("loop.tasks", f"{settings.loop.tasks} must be at least 1 (the number of tasks to run)")
    if settings.eval.ray_retries < 0:
        raise _bad("eval.ray_retries", f"{settings.eval.ray_retries} must be 0 or more (times a run whose Ray "
                   "worker died is started again)")
    if settings.loop.critic_only_retries < 1:
        raise _bad("loop.critic_only_retries", f"{settings.loop.critic_only_retries} must be at least 1 (attempts "
                   "for a task without checks)")
    if not 1 <= settings.loop.words_agreement <= 5:
        raise _bad("loop.words_agreement", f"{settings.loop.words_agreement} must be 1 to 5 (times a person's words "
                   "are derived into checks; 1 = once)")
    if settings.loop.retries < 1:
        raise _bad("loop.retries", f"{settings.loop.retries} must be at least 1 (attempts per task)")
    if not 0.0 <= settings.loop.min_success <= 1.0:
        raise _bad("loop.min_success", f"{settings.loop.min_success:g} must be a success rate between 0 and 1 "
                   "(e.g. 0.8 for 80%)")
    if settings.loop.top_k < 0:
        raise _bad("loop.top_k", f"{settings.loop.top_k} must be 0 or more")
    if settings.llm.ollama_keep_alive and not _KEEP_ALIVE.fullmatch(settings.llm.ollama_keep_alive.strip()):
        raise ConfigError(f"llm.ollama_keep_alive: {settings.llm.ollama_keep_alive!r} is not a duration; use e.g. "
                          "30m, 1h, 90s, a number of seconds, -1 (keep loaded) or \"\" (the server's default)")
    for role in ROLES:
        if settings.llm.roles[role].max_tokens < 1:
            raise ConfigError(f"llm.roles.{role}.max_tokens: {settings.llm.roles[role].max_tokens} must be at least 1")
        if not 0.0 <= settings.llm.roles[role].temperature <= 2.0:
            raise _bad(f"llm.roles.{role}.temperature", f"{settings.llm.roles[role].temperature:g} must be "
                       "between 0 and 2")
        retry = settings.llm.roles[role].retry_temperature
        if retry is not None and not 0.0 <= retry <= 2.0:
            raise _bad(f"llm.roles.{role}.retry_temperature", f"{retry:g} must be between 0 and 2")


def load_settings(
    overrides: Mapping[str, Any] | None = None,
    environ: Mapping[str, str] | None = None,
    path: Path | None = None,
) -> Settings:
    """Build the settings from all layers. `overrides` are dotted keys from CLI flags (None values skipped)."""
    settings = Settings()
    environ = os.environ if environ is None else environ
    file = path if path is not None else config_file(environ)
    data = read_config_file(file, explicit=path is None and bool(environ.get("RVLAB_CONFIG")))
    if data:
        _apply(settings, data, str(file))
    _env_layer(settings, environ)
    for dotted, value in (overrides or {}).items():
        if value is not None:
            set_dotted(settings, dotted, value, f"option for {dotted}")
    validate(settings)
    return settings
