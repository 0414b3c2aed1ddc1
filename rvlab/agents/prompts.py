"""Prompt templates, their rendering, compact formatting of what goes into them, and token accounting.

Why here and not in each agent: every agent needs the same three things, and they must agree exactly.
1. Templates are plain text files (`prompts/<name>.txt`) with `$name` placeholders (string.Template), so
   JSON and Python braces in a template never collide with placeholders; `$$` is a literal dollar. A
   user copy in `<config dir>/prompts/` overrides the repository's. Rendering is single-pass: text that
   came from an LLM (a task description) and contains `$task` is never expanded again.
2. Scene state goes into prompts in one compact, line-per-object form that a 1.5B model can read (names,
   positions in metres to the millimetre, sizes) and that `parse_observation_text` reads back, so the
   scripted stand-in answers from the prompt exactly as a model must.
3. `count_tokens` is the one approximate counter used to log every prompt's size (and by the scripted
   backend), so sizes are comparable across backends that do not report their own counts.
"""

from __future__ import annotations

import json
import math
import re
import string
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from rvlab import config
from rvlab.agents.llm.base import LLMBackend, LLMResponse, Message, TokenCallback

TEMPLATE_NAMES = ("curriculum", "request", "planner", "critic", "reflection")
SYSTEM_SEPARATOR = "---"
"""A line holding only `---` splits a template into a system message (above) and the user message."""


class PromptError(ValueError):
    """A template is missing, or rendering it lacks a value; the message names the template and the fix."""


# --------------------------------------------------------------------------------------------- templates

def template_dirs() -> list[Path]:
    """Where templates are looked up, first match wins: the user's override dir, then the repository."""
    return [config.config_dir() / "prompts", config.REPO_ROOT / "prompts"]


def template_path(name: str) -> Path:
    for directory in template_dirs():
        path = directory / f"{name}.txt"
        if path.is_file():
            return path
    looked = ", ".join(str(d / f"{name}.txt") for d in template_dirs())
    raise PromptError(f"prompt template {name!r} not found (looked in {looked}); templates are "
                      f"{', '.join(TEMPLATE_NAMES)}")


def load_template(name: str) -> str:
    return template_path(name).read_text(encoding="utf-8")


def load_table(name: str) -> dict[str, Any]:
    """A prompt's table of texts, `<name>.toml` (user prompt dir first): the lines a template takes in one of
    several forms. A broken file is a `PromptError` naming it."""
    for directory in template_dirs():
        path = directory / f"{name}.toml"
        if path.is_file():
            try:
                return tomllib.loads(path.read_text(encoding="utf-8"))
            except tomllib.TOMLDecodeError as exc:
                raise PromptError(f"{path}: not valid TOML ({exc})") from None
    raise PromptError(f"prompt table {name!r} not found (looked in "
                      f"{', '.join(str(d / (name + '.toml')) for d in template_dirs())})")


def load_example(name: str) -> str:
    """A few-shot skill example, `examples/<name>.py`, from the user's prompt dir or the repo's."""
    for directory in template_dirs():
        path = directory / "examples" / f"{name}.py"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    raise PromptError(f"example {name!r} not found (looked in "
                      f"{', '.join(str(d / 'examples') for d in template_dirs())})")


def load_example_template(filename: str) -> str:
    """An example that is a template (`examples/<filename>`, filled in per prompt), user prompt dir first."""
    for directory in template_dirs():
        path = directory / "examples" / filename
        if path.is_file():
            return path.read_text(encoding="utf-8")
    raise PromptError(f"example template {filename!r} not found (looked in "
                      f"{', '.join(str(d / 'examples') for d in template_dirs())})")


def placeholders(template: str) -> set[str]:
    """The placeholder names a template uses (`$name` and `${name}`)."""
    names: set[str] = set()
    for match in string.Template.pattern.finditer(template):
        named = match.group("named") or match.group("braced")
        if named:
            names.add(named)
    return names


def render_text(template: str, values: Mapping[str, Any], name: str = "<inline>") -> str:
    """Substitute every placeholder; a missing value is an error naming the template and the placeholder."""
    missing = sorted(placeholders(template) - set(values))
    if missing:
        given = ", ".join(sorted(values)) or "none"
        raise PromptError(f"prompt template {name!r} needs placeholder(s) {', '.join('$' + m for m in missing)}"
                          f" but no value was given (values given: {given})")
    try:
        text = string.Template(template).substitute({k: str(v) for k, v in values.items()})
    except ValueError as exc:  # a stray `$` that is not a placeholder
        raise PromptError(f"prompt template {name!r}: {exc}; write a literal dollar as $$") from None
    return re.sub(r"\n{3,}", "\n\n", text).strip() + "\n"


def render(name: str, **values: Any) -> str:
    """Load template `name` (user override first) and fill it in."""
    return render_text(load_template(name), values, name)


def to_messages(text: str) -> list[Message]:
    """Split a rendered prompt at its first `---` line into a system and a user message."""
    lines = text.split("\n")
    for i, line in enumerate(lines):
        if line.strip() == SYSTEM_SEPARATOR:
            system = "\n".join(lines[:i]).strip()
            user = "\n".join(lines[i + 1:]).strip()
            return ([Message("system", system)] if system else []) + [Message("user", user)]
    return [Message("user", text.strip())]


# ------------------------------------------------------------------------------------------------ tokens

_TOKEN_RE = re.compile(r"[A-Za-z]+|\d|\n+|[ \t]{2,}|[^\sA-Za-z\d]+|[^\x00-\x7f]")


def count_tokens(text: str) -> int:
    """Approximate BPE token count of `text` (not a real tokenizer; within about +-20% of Qwen2.5's).

    Modelled on Qwen/GPT-style byte-pair encoders: a word is one token per ~6 letters, every digit is its
    own token (Qwen splits numbers digit by digit, which makes coordinates expensive), runs of
    punctuation merge in pairs, a run of newlines or of indentation is one token, single spaces merge
    into the following word. Used wherever a backend reports no counts of its own, and marked estimated.
    """
    total = 0
    for piece in _TOKEN_RE.findall(text):
        first = piece[0]
        if first.isalpha() and first.isascii():
            total += max(1, round(len(piece) / 6))
        elif first.isdigit() or first == "\n" or first in " \t":
            total += 1
        elif not first.isascii():
            total += 1
        else:
            total += math.ceil(len(piece) / 2)
    return total


# ------------------------------------------------------------------------------------------- LLM calls

@dataclass
class LLMCall:
    """One request to the backend and its answer, with the prompt's estimated size for the logs."""

    role: str
    prompt: str
    response: LLMResponse
    prompt_tokens_estimate: int

    def to_dict(self) -> dict[str, Any]:
        r = self.response
        return {"role": self.role, "prompt_tokens_estimate": self.prompt_tokens_estimate,
                "prompt_tokens": r.prompt_tokens, "completion_tokens": r.completion_tokens,
                "latency_s": r.latency_s, "model": r.model, "backend": r.backend}


def ask(llm: LLMBackend, settings: config.Settings, role: str, prompt: str, *,
        json_schema: dict[str, Any] | None = None, on_token: TokenCallback | None = None,
        retry: bool = False) -> LLMCall:
    """Send a rendered prompt with the role's model, temperature and token limit from the settings.

    The JSON schema is passed only when `llm.structured_output` is on (a setting, not a model special case).
    `retry`: a re-ask after refused replies, at the role's `retry_temperature` where it has one.
    """
    role_settings = settings.llm.role(role)
    temperature = role_settings.temperature
    if retry and role_settings.retry_temperature is not None:
        temperature = role_settings.retry_temperature
    response = llm.complete(
        role, to_messages(prompt), temperature=temperature, max_tokens=role_settings.max_tokens,
        model=settings.llm.model_for(role), json_schema=json_schema if settings.llm.structured_output else None,
        on_token=on_token)
    return LLMCall(role=role, prompt=prompt, response=response, prompt_tokens_estimate=count_tokens(prompt))


# -------------------------------------------------------------------------------------------------- JSON

class JSONExtractError(ValueError):
    """No JSON object could be read from an LLM reply; the message says what was wrong."""


def _balanced_objects(text: str) -> Iterable[str]:
    """Every top-level `{...}` span, respecting strings, in order of appearance."""
    depth, start, in_str, escape = 0, -1, False, False
    for i, ch in enumerate(text):
        if in_str:
            if escape:
                escape = False
            elif ch == "\\":
                escape = True
            elif ch == '"':
                in_str = False
            continue
        if ch == '"' and depth > 0:
            in_str = True
        elif ch == "{":
            if depth == 0:
                start = i
            depth += 1
        elif ch == "}" and depth > 0:
            depth -= 1
            if depth == 0:
                yield text[start:i + 1]


def extract_json(text: str, prefer_keys: Sequence[str] = ()) -> dict[str, Any]:
    """The JSON object in an LLM reply: bare, fenced, or with prose before and after it.

    With several objects, the first one holding any of `prefer_keys` wins (else the first that parses).
    Trailing commas, the most common small-model slip, are tolerated.
    """
    if not text or not text.strip():
        raise JSONExtractError("the reply was empty; expected one JSON object")
    candidates = list(_balanced_objects(text))
    if not candidates:
        raise JSONExtractError("no JSON object ({...}) found in the reply")
    parsed: list[dict[str, Any]] = []
    first_error = ""
    for candidate in candidates:
        for attempt in (candidate, re.sub(r",\s*([}\]])", r"\1", candidate)):
            try:
                value = json.loads(attempt)
            except json.JSONDecodeError as exc:
                first_error = first_error or f"{exc.msg} at line {exc.lineno} column {exc.colno}"
                continue
            if isinstance(value, dict):
                parsed.append(value)
            break
    if not parsed:
        raise JSONExtractError(f"the reply's JSON does not parse: {first_error}")
    for value in parsed:
        if any(k in value for k in prefer_keys):
            return value
    return parsed[0]


# ------------------------------------------------------------------------------------------ formatting

FIXED_BELOW = 1e6
"""Numbers at least this large are written in exponent form (`1e+308`): nothing in a scene is a kilometre
away, so such a number is a person's or a model's typo, and fixed point would echo it with 300 digits."""


def fmt_num(value: float, digits: int = 3) -> str:
    """A number at millimetre precision, without `-0.000` (a huge one shortened, see FIXED_BELOW)."""
    if abs(float(value)) >= FIXED_BELOW:
        return f"{float(value):.{digits}g}"
    text = f"{float(value):.{digits}f}"
    return "0." + "0" * digits if text == "-0." + "0" * digits else text


def _trim(value: float, digits: int = 3) -> str:
    """`0.05` rather than `0.050`: sizes and yaw do not need a fixed width, and every digit is a token."""
    text = fmt_num(value, digits).rstrip("0").rstrip(".")
    return text if text not in ("", "-0") else "0"


def fmt_vec(values: Sequence[float], digits: int = 3) -> str:
    return "[" + ", ".join(fmt_num(v, digits) for v in values) + "]"


def format_observation(obs: Mapping[str, Any], *, gripper: bool = True) -> str:
    """The compact scene description every prompt uses (read back by `parse_observation_text`).

    One line per object: `cube_red: [x, y, z] red box 0.05 yaw 0` (centre, metres; one size for a cube,
    else sx x sy x sz), then the box and the gripper. The numbers are most of the tokens, and what a model
    must use.
    """
    lines = []
    for name, o in (obs.get("objects") or {}).items():
        sizes = [_trim(s) for s in o.get("size", [0, 0, 0])]
        size = sizes[0] if len(set(sizes)) == 1 else "x".join(sizes)
        lines.append(f"{name}: {fmt_vec(o['position'])} {o.get('color', '?')} {o.get('shape', 'box')} {size}"
                     f" yaw {_trim(o.get('yaw', 0.0), 2)}")
    box = obs.get("box")
    if box:
        s = box["size"]
        lines.append(f"box: floor centre {fmt_vec(box['position'])}, inner {fmt_num(s[0])}x{fmt_num(s[1])},"
                     f" wall height {fmt_num(s[2])}")
    else:
        lines.append("box: none in this scene")
    lines += [fixture_line(name, f) for name, f in (obs.get("articulated") or {}).items()]
    if gripper and "ee_position" in obs:
        holding = obs.get("holding") or "nothing"
        lines.append(f"gripper: at {fmt_vec(obs['ee_position'])}, width {fmt_num(obs.get('gripper_width', 0.0))},"
                     f" holding {holding}")
    return "\n".join(lines)


def fixture_line(name: str, f: Mapping[str, Any]) -> str:
    """`drawer: drawer open 0.00 (joint 0 in [0, 0.1] m), handle [..], inside floor centre [..] 0.128x0.116, depth
    0.058, yaw 0` (read back by `parse_observation_text`): a fixture's kind, how far open, where to take it and
    where things go in. Only scenes with fixtures have any, so every other prompt is unchanged."""
    lid = f.get("kind") == "lid_box"
    lo, hi = f["limits"]
    inner = f["interior"]
    return (f"{name}: {'lidded box' if lid else 'drawer'} open {float(f['open_fraction']):.2f} (joint "
            f"{_trim(float(f['joint_position']))} in [{_trim(lo)}, {_trim(hi)}] {'rad' if lid else 'm'}), handle "
            f"{fmt_vec(f['handle'])}, inside floor centre {fmt_vec(inner['center'])} {fmt_num(inner['size'][0])}x"
            f"{fmt_num(inner['size'][1])}, depth {fmt_num(inner['size'][2])}, yaw {_trim(float(inner['yaw']), 2)}")


_NUM = r"-?\d+(?:\.\d+)?"
_OBJ_LINE = re.compile(rf"^(?P<name>[A-Za-z_][\w]*): \[(?P<pos>{_NUM}, {_NUM}, {_NUM})\] (?P<color>\S+) "
                       rf"(?P<shape>\w+) (?P<sx>{_NUM})(?:x(?P<sy>{_NUM})x(?P<sz>{_NUM}))? yaw (?P<yaw>{_NUM})\s*$", re.M)
_BOX_LINE = re.compile(rf"^box: floor centre \[(?P<pos>{_NUM}, {_NUM}, {_NUM})\], inner (?P<ix>{_NUM})x(?P<iy>{_NUM}),"
                       rf" wall height (?P<h>{_NUM})", re.M)
_FIXTURE_LINE = re.compile(
    rf"^(?P<name>[A-Za-z_]\w*): (?P<kind>drawer|lidded box) open (?P<frac>{_NUM}) \(joint (?P<q>{_NUM}) in "
    rf"\[(?P<lo>{_NUM}), (?P<hi>{_NUM})\] (?:m|rad)\), handle \[(?P<handle>{_NUM}, {_NUM}, {_NUM})\], inside floor "
    rf"centre \[(?P<centre>{_NUM}, {_NUM}, {_NUM})\] (?P<ix>{_NUM})x(?P<iy>{_NUM}), depth (?P<depth>{_NUM}), "
    rf"yaw (?P<yaw>{_NUM})\s*$", re.M)
_GRIPPER_LINE = re.compile(rf"^gripper: at \[(?P<pos>{_NUM}, {_NUM}, {_NUM})\], width (?P<w>{_NUM}), holding (?P<h>\S+)",
                           re.M)


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def parse_observation_text(text: str) -> dict[str, Any]:
    """Read `format_observation` output back into an observation dict (millimetre precision)."""
    objects = {}
    for m in _OBJ_LINE.finditer(text):
        objects[m["name"]] = {"position": _floats(m["pos"]), "yaw": float(m["yaw"]), "color": m["color"],
                              "shape": m["shape"],
                              "size": [float(m["sx"]), float(m["sy"] or m["sx"]), float(m["sz"] or m["sx"])]}
    obs: dict[str, Any] = {"objects": objects, "box": None, "holding": None}
    box = _BOX_LINE.search(text)
    if box:
        obs["box"] = {"position": _floats(box["pos"]), "size": [float(box["ix"]), float(box["iy"]), float(box["h"])]}
    fixtures = {m["name"]: {"kind": "lid_box" if m["kind"] == "lidded box" else "drawer",
                            "joint_position": float(m["q"]), "limits": [float(m["lo"]), float(m["hi"])],
                            "open_fraction": float(m["frac"]), "handle": _floats(m["handle"]),
                            "interior": {"center": _floats(m["centre"]),
                                         "size": [float(m["ix"]), float(m["iy"]), float(m["depth"])],
                                         "yaw": float(m["yaw"])}}
                for m in _FIXTURE_LINE.finditer(text)}
    if fixtures:  # only a scene with fixtures has the key, as in the world's observation
        obs["articulated"] = fixtures
    grip = _GRIPPER_LINE.search(text)
    if grip:
        obs["ee_position"] = _floats(grip["pos"])
        obs["gripper_width"] = float(grip["w"])
        obs["holding"] = None if grip["h"] == "nothing" else grip["h"]
    return obs


# ---------------------------------------------------------------------------------------------- skills

@dataclass
class SkillInfo:
    """What a prompt shows of a library skill: its name, keyword arguments with defaults, description.

    `from_any` accepts the library's SkillRecord (kwargs as KwargSpec), a search hit wrapping one, or a
    plain dict, so the agents do not depend on the library's classes.
    """

    name: str
    description: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    tags: list[str] = field(default_factory=list)
    accepts_any_kwargs: bool = False

    @classmethod
    def from_any(cls, item: Any) -> "SkillInfo":
        if isinstance(item, SkillInfo):
            return item
        get: Callable[[str, Any], Any]
        if isinstance(item, Mapping):
            get = lambda k, d=None: item.get(k, d)  # noqa: E731
        else:
            inner = getattr(item, "record", None)  # a search hit wrapping a record
            src = inner if inner is not None and not hasattr(item, "kwargs") else item
            get = lambda k, d=None: getattr(src, k, d)  # noqa: E731
        raw = get("params", None)
        if raw is None:
            raw = get("kwargs", None)
        params: dict[str, Any] = {}
        if isinstance(raw, Mapping):
            params = dict(raw)
        elif isinstance(raw, (list, tuple)):
            for spec in raw:
                if isinstance(spec, Mapping):
                    params[str(spec.get("name"))] = spec.get("default_source") or spec.get("default")
                else:
                    source = getattr(spec, "default_source", None)
                    params[str(getattr(spec, "name"))] = source if source is not None else getattr(spec, "default", None)
        return cls(name=str(get("name", "")), description=str(get("description", "") or ""), params=params,
                   tags=list(get("tags", []) or []), accepts_any_kwargs=bool(get("accepts_any_kwargs", False)))


def literal(value: Any) -> str:
    """A default value as Python source the way prompts show it (short floats, double-quoted strings)."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        if abs(value) >= 100 or value != value:
            return repr(value)
        text = fmt_num(value, 4).rstrip("0")
        return text + "0" if text.endswith(".") else text
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))}: {literal(v)}" for k, v in value.items()) + "}"
    return repr(value)


def format_signature(skill: SkillInfo) -> str:
    args = [f"{k}={literal(v)}" for k, v in skill.params.items()]
    if skill.accepts_any_kwargs:
        args.append("**kwargs")
    return f"{skill.name}({', '.join(args)})"


def format_skills(skills: Iterable[Any], *, with_params: bool = True, max_description: int = 220) -> str:
    """One line a skill: `- name(kw=default, ...): description` (or without kwargs for summaries)."""
    lines = []
    for item in skills:
        info = SkillInfo.from_any(item)
        desc = " ".join(info.description.split())
        if len(desc) > max_description:
            desc = desc[:max_description - 3] + "..."
        head = format_signature(info) if with_params else info.name
        lines.append(f"- {head}: {desc}" if desc else f"- {head}")
    return "\n".join(lines) if lines else "(none)"


_SKILL_LINE = re.compile(r"^- (?P<name>[A-Za-z_]\w*)(?:\((?P<params>.*)\))?(?:: (?P<desc>.*))?$", re.M)


def parse_skills_text(text: str) -> list[tuple[str, str]]:
    """(name, parameter text) of each `format_skills` line; used by the scripted backend."""
    return [(m["name"], m["params"] or "") for m in _SKILL_LINE.finditer(text)]


# ------------------------------------------------------------------------------------------- sections

_HEADING = re.compile(r"^## (.+?)\s*$", re.M)


def sections(text: str) -> dict[str, str]:
    """`## Heading` sections of a rendered prompt, keyed by lower-cased heading (first word group)."""
    out: dict[str, str] = {}
    matches = list(_HEADING.finditer(text))
    for i, m in enumerate(matches):
        end = matches[i + 1].start() if i + 1 < len(matches) else len(text)
        key = m.group(1).strip().lower()
        out.setdefault(key, text[m.end():end].strip("\n"))
    return out


def one_line(text: Any, limit: int = 400) -> str:
    """LLM- or user-written text made safe to embed in a prompt line: no newlines, fences or headings."""
    cleaned = " ".join(str(text).replace("```", "'''").split())
    return cleaned if len(cleaned) <= limit else cleaned[:limit - 3] + "..."
