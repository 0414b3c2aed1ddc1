"""Writing the lab's settings back to rvlab.toml: the edited keys merged into what the file already has.

Only the keys the person changed on the Settings screen are written (a key set to None is removed); other settings in the file are kept (comments are not:
the file is re-serialised). No TOML writer is a dependency, so this writes the small subset TOML needs here.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return json.dumps(str(v))  # a JSON string is a valid TOML basic string


def dumps(data: dict[str, Any]) -> str:
    lines: list[str] = []

    def table(prefix: str, d: dict[str, Any]) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and v is not None}
        tables = {k: v for k, v in d.items() if isinstance(v, dict)}
        if scalars and prefix:
            lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_value(v)}")
        if scalars:
            lines.append("")
        for k, v in tables.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", data)
    return "\n".join(lines).rstrip() + "\n"


def merge(base: dict[str, Any], dotted: dict[str, Any]) -> dict[str, Any]:
    out = json.loads(json.dumps(base))
    for key, value in dotted.items():
        cursor = out
        parts = key.split(".")
        for part in parts[:-1]:
            cursor = cursor.setdefault(part, {})
        if value is None:
            cursor.pop(parts[-1], None)  # TOML has no null: no value is no key
        else:
            cursor[parts[-1]] = value
    return out


def save(path: Path, dotted: dict[str, Any]) -> None:
    existing: dict[str, Any] = {}
    if path.is_file():
        existing = tomllib.loads(path.read_text(encoding="utf-8"))
    text = dumps(merge(existing, dotted))
    tomllib.loads(text)  # never write a file the next start cannot read
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
